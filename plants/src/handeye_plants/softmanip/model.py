"""The body in exudyn: one kinematic tree of bending and twisting joints, generalized-α.

Each of the ``segments`` joints is a RevoluteX, a RevoluteY and a RevoluteZ at the same
point (x bend, y bend, twist), so the tree has 3·N minimal coordinates and no
constraints. The silicone's elasticity and the chambers' actuation are the tree's own
joint PD terms, evaluated in C++:

* stiffness ``k = EI/ℓ`` in bending and ``GJ/ℓ`` in twist;
* rest angles from the chambers' curvature
  (:meth:`~handeye_plants.softmanip.body.SoftBody.curvature`) and their helices' twist;
* damping ``τ·k``, τ following the payload so that the first mode keeps its damping
  ratio (:meth:`~handeye_plants.softmanip.body.SoftBody.damping_time`).

Gravity, the payload (mass of the last link) and an external push (a force on one link)
act on the links. The axial elongation changes the joints' offsets (quasi-static: the
axial mode, near 1 kHz, is far above the 20 Hz frame rate).

Why implicit: the chain's highest modes reach ~3000 rad/s and damping proportional to
stiffness makes them stiffer still, which an explicit RK4 would need steps of a few tens
of microseconds for; generalized-α at 5 ms stays within 0.3° of a 0.2 ms reference in the
fastest transient (docs/plants/soft-manipulator.md).
"""

from __future__ import annotations

import math
from typing import Any

import exudyn as _exudyn
import numpy as np

from handeye_hal.arrays import FloatArray
from handeye_hal.errors import SimulationDivergedError
from handeye_plants.softmanip.body import SoftBody

__all__ = ["BodyModel", "rest_angles"]

exu: Any = _exudyn  # its bundled stubs do not match the runtime API
GRAVITY = 9.81


def rest_angles(body: SoftBody, pressures: FloatArray, twist: bool = True) -> FloatArray:
    """Joint rest angles (3·segments,) [rad]: each joint bends by ``|κ|·ℓ`` about the
    curvature's axis, split exactly into an x then a y rotation with the same tip
    direction (``ay = asin(ny·sin θ)``, ``ax = atan2(nx·sin θ, cos θ)``), and twists by
    its share of the helices' twist (none without ``twist``)."""
    kappa = body.curvature(pressures)
    theta = float(np.hypot(*kappa)) * body.segment_length
    az = body.twist(pressures) / body.segments if twist else 0.0
    if theta == 0.0:
        return np.tile([0.0, 0.0, az], body.segments)
    nx, ny = kappa * body.segment_length / theta
    ax = math.atan2(nx * math.sin(theta), math.cos(theta))
    ay = math.asin(ny * math.sin(theta))
    return np.tile([ax, ay, az], body.segments)


class BodyModel:
    """The exudyn model of ``body``, stepped one control period at a time.

    Parameters
    ----------
    body : SoftBody
    step : float
        Integration step [s].
    spectral_radius : float
        Generalized-α's spectral radius at infinite frequency (numerical damping of the
        chain's highest modes).
    """

    def __init__(self, body: SoftBody, *, step: float = 0.005,
                 spectral_radius: float = 0.8) -> None:
        self.body = body
        self.step_size = step
        n = self.n = 3 * body.segments
        self._payload = 0.0
        self._gravity = np.array([0.0, 0.0, GRAVITY])
        self._push = (body.segments // 2, np.zeros(3))
        self._stretch = 0.0
        self._sc = exu.SystemContainer()
        self._mbs = self._sc.AddSystem()
        self._node = self._mbs.AddNode(exu.itemInterface.NodeGenericODE2(
            referenceCoordinates=[0.0] * n, initialCoordinates=[0.0] * n,
            initialCoordinates_t=[0.0] * n, numberOfODE2Coordinates=n))
        k = self._stiffness()
        self._tree = self._mbs.AddObject(exu.itemInterface.ObjectKinematicTree(
            nodeNumber=self._node,
            jointTypes=[exu.JointType.RevoluteX, exu.JointType.RevoluteY,
                        exu.JointType.RevoluteZ] * body.segments,
            linkParents=list(range(-1, n - 1)),
            jointTransformations=exu.Matrix3DList([np.eye(3)] * n),
            jointOffsets=exu.Vector3DList(self._offsets(0.0)),
            linkInertiasCOM=exu.Matrix3DList(self._inertias(0.0)),
            linkCOMs=exu.Vector3DList(self._coms(0.0)),
            linkMasses=self._masses(0.0), gravity=list(self._gravity),
            linkForces=exu.Vector3DList([[0.0, 0.0, 0.0]] * n),
            jointPControlVector=k, jointDControlVector=body.damping_time(0.0) * k,
            jointPositionOffsetVector=np.zeros(n), jointVelocityOffsetVector=np.zeros(n),
            visualization=exu.itemInterface.VObjectKinematicTree(show=False)))
        self._mbs.Assemble()
        self._settings = self._solver_settings(step, spectral_radius)
        self._solver = exu.MainSolverImplicitSecondOrder()
        self._solver.InitializeSolver(self._mbs, self._settings)
        self.time = 0.0

    # -- construction -------------------------------------------------------------------
    def _link_lengths(self, stretch: float) -> FloatArray:
        lengths = np.full(self.body.segments, self.body.segment_length * (1 + stretch))
        lengths[-1] /= 2
        return lengths

    def _offsets(self, stretch: float) -> list[list[float]]:
        """Joint k (x, then y at the same point) sits one segment after joint k−1; the
        first half a segment from the base."""
        step = self.body.segment_length * (1 + stretch)
        offsets = []
        for k in range(self.body.segments):
            offsets += [[0.0, 0.0, step / 2 if k == 0 else step], [0.0, 0.0, 0.0],
                        [0.0, 0.0, 0.0]]
        return offsets

    def _stiffness(self) -> FloatArray:
        """Bending, bending, torsion per joint [N·m/rad]: GJ = (2/3)·EI (G = E/3, J = 2I)."""
        bend = self.body.joint_stiffness
        return np.tile([bend, bend, 2.0 / 3.0 * bend], self.body.segments)

    def _masses(self, payload: float) -> list[float]:
        """The x joints' links are massless; each y joint's link carries the segment."""
        masses = []
        for m in self.body.link_masses(payload):
            masses += [0.0, 0.0, float(m)]
        return masses

    def _coms(self, payload: float) -> list[list[float]]:
        coms = []
        lengths = self._link_lengths(self._stretch)
        body = (self.body.mass - self.body.tip_mass) / self.body.length
        for k, length in enumerate(lengths):
            centre = length / 2
            if k == self.body.segments - 1:  # the camera and payload sit at the tip
                tip = self.body.tip_mass + payload
                centre = (body * length * length / 2 + tip * length) / (body * length + tip)
            coms += [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, centre]]
        return coms

    def _inertias(self, payload: float) -> list[FloatArray]:
        radius = self.body.diameter / 2
        inertias = []
        for m, length in zip(self.body.link_masses(payload),
                             self._link_lengths(self._stretch), strict=True):
            lateral = m * (3 * radius**2 + length**2) / 12
            inertias += [np.zeros((3, 3)), np.zeros((3, 3)),
                         np.diag([lateral, lateral, m * radius**2 / 2])]
        return inertias

    @staticmethod
    def _solver_settings(step: float, spectral_radius: float) -> Any:
        settings = exu.SimulationSettings()
        settings.solution.file.write = False  # never write ./solution/ files
        settings.solution.sensors.active = False
        settings.timeIntegration.verboseMode = 0
        settings.timeIntegration.numberOfSteps = 1
        settings.timeIntegration.endTime = step
        settings.timeIntegration.generalizedAlpha.spectralRadius = spectral_radius
        settings.timeIntegration.newton.useModifiedNewton = True
        # angles to 1e-8 rad are plenty; the default 1e-8 relative costs 20 % more. The
        # solver halves its step where Newton fails (a sudden full bend, a dropped load).
        settings.timeIntegration.newton.relativeTolerance = 1e-5
        settings.timeIntegration.newton.absoluteTolerance = 1e-8
        settings.timeIntegration.adaptiveStep = True
        return settings

    # -- inputs -------------------------------------------------------------------------
    def set_rest(self, angles: FloatArray, stretch: float) -> None:
        """Rest angles of the joints (3·segments,) [rad] and the axial strain [1]."""
        self._mbs.SetObjectParameter(self._tree, "jointPositionOffsetVector",
                                     np.asarray(angles, dtype=float))
        if stretch != self._stretch:
            self._stretch = stretch
            self._mbs.SetObjectParameter(self._tree, "jointOffsets",
                                         exu.Vector3DList(self._offsets(stretch)))
            self._set_inertia()

    def set_payload(self, payload: float) -> None:
        """Mass hung at the tip [kg]."""
        if payload != self._payload:
            self._payload = payload
            self._set_inertia()

    def _set_inertia(self) -> None:
        p = self._payload
        k = self._stiffness()
        self._mbs.SetObjectParameter(self._tree, "jointDControlVector",
                                     self.body.damping_time(p) * k)
        self._mbs.SetObjectParameter(self._tree, "linkMasses", self._masses(p))
        self._mbs.SetObjectParameter(self._tree, "linkCOMs", exu.Vector3DList(self._coms(p)))
        self._mbs.SetObjectParameter(self._tree, "linkInertiasCOM",
                                     exu.Matrix3DList(self._inertias(p)))

    def set_gravity(self, gravity: FloatArray) -> None:
        """Gravity in the base frame [m/s²] (the mount's orientation)."""
        gravity = np.asarray(gravity, dtype=float)
        if np.array_equal(gravity, self._gravity):
            return
        self._gravity = gravity
        self._mbs.SetObjectParameter(self._tree, "gravity", list(self._gravity))

    def set_push(self, segment: int, force: FloatArray) -> None:
        """An external force [N] in the base frame on the link of joint ``segment``."""
        force = np.asarray(force, dtype=float)
        if segment == self._push[0] and np.array_equal(force, self._push[1]):
            return
        self._push = (segment, force)
        forces = [[0.0, 0.0, 0.0]] * self.n
        forces[3 * segment + 2] = list(self._push[1])
        self._mbs.SetObjectParameter(self._tree, "linkForces", exu.Vector3DList(forces))

    # -- stepping and state ---------------------------------------------------------------
    def advance(self, duration: float, *, restart: bool = True) -> None:
        """Integrate ``duration`` [s] in steps of at most ``step`` with the current inputs.

        With ``restart`` the integrator starts afresh from (q, q̇) (consistent
        accelerations, a new Jacobian): the result is then a function of the state and
        the inputs alone, so a restored snapshot replays exactly. The plant restarts once
        per control period.
        """
        if restart:
            self.set_state(self.angles(), self.velocities(), self.time)
        it = self._solver.it
        it.numberOfSteps = max(1, math.ceil(duration / self.step_size - 1e-9))
        it.endTime = self.time + duration
        self._solver.SolveSteps(self._mbs, self._settings)
        self.time = self._solver.it.endTime
        q = self.angles()
        if not np.all(np.isfinite(q)) or np.max(np.abs(q)) > math.pi:
            raise SimulationDivergedError(
                f"the soft manipulator's joint angles diverged at t = {self.time:.3f} s "
                f"(max |angle| {np.max(np.abs(q)):.3g} rad); reduce the step, the push or "
                "the payload")

    def angles(self) -> FloatArray:
        """Joint angles (3·segments,) [rad]."""
        return np.array(self._mbs.systemData.GetODE2Coordinates())

    def velocities(self) -> FloatArray:
        return np.array(self._mbs.systemData.GetODE2Coordinates_t())

    def get_state(self) -> dict[str, FloatArray]:
        return {"angles": self.angles(), "velocities": self.velocities(),
                "model_time": np.array([self.time])}

    def set_state(self, angles: FloatArray, velocities: FloatArray, time: float) -> None:
        """Restore joint angles and velocities at ``time`` [s] (inputs are set apart)."""
        config = exu.ConfigurationType.Initial
        self._mbs.systemData.SetODE2Coordinates(np.asarray(angles, dtype=float), config)
        self._mbs.systemData.SetODE2Coordinates_t(np.asarray(velocities, dtype=float), config)
        self._solver.InitializeSolverInitialConditions(self._mbs, self._settings)
        self._solver.it.currentTime = time
        self._solver.it.startTime = time
        self.time = time
