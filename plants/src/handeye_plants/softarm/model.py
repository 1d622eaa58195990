"""The arm in exudyn: one kinematic tree, the muscle law as a user function, RK4 stepping.

Modelling choices (measured in ``shared/design/exudyn-notes.md``): an
``ObjectKinematicTree`` with minimal joint coordinates and explicit RK44 at a fixed step;
the joint torques ``τ = r·(T1 − T2) − d·ω − (end stop)`` computed by an
``exudyn.symbolic`` user function evaluated in C++. Pressures follow the valve path of
:class:`~handeye_plants.softarm.valves.ValveSegment` *inside* the user function, and the
slow rubber states enter as effective diameters, both as named symbolic variables set once
per control period. Locked joints are not in the tree: the links they join are merged into
one rigid body.

A plain Python force callback with the same law is available (``force_law="python"``) as
the benchmark's baseline.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import exudyn as _exudyn
import numpy as np
from exudyn.rigidBodyUtilities import RigidBodyInertia, TreeLink

from handeye_hal.arrays import FloatArray
from handeye_plants.softarm.parameters import (
    JOINTS,
    MuscleLaw,
    axis_inertia,
    joint_positions,
    link_bodies,
)
from handeye_plants.softarm.valves import ValveSegment

__all__ = ["ArmModel"]

exu: Any = _exudyn  # its bundled stubs do not match the runtime API
esym = exu.symbolic
GRAVITY = 9.81
_TUBE_FIELDS = 6
END_STOP_MARGIN = math.radians(2.0)
"""The mechanical end stops sit this far beyond the nominal joint range [rad] (assumed)."""


def _merged_inertia(bodies: Sequence[tuple[float, FloatArray, FloatArray]], origin: FloatArray
                    ) -> RigidBodyInertia:
    """One rigid body from several (mass, COM, inertia at COM), COM relative to ``origin``."""
    mass = sum(b[0] for b in bodies)
    com = sum(b[0] * b[1] for b in bodies) / mass
    inertia = np.zeros((3, 3))
    for m, c, i in bodies:
        d = c - com
        inertia += i + m * (d @ d * np.eye(3) - np.outer(d, d))
    return RigidBodyInertia(mass=mass, inertiaTensor=inertia, com=com - origin,
                            inertiaTensorAtCOM=True)


class ArmModel:
    """Exudyn model of the arm with ``active`` joints (0-based indices into ``JOINTS``).

    Parameters
    ----------
    active : tuple of int
    law : MuscleLaw
    payload : float
        [kg]
    damping_ratio : float
        Joint viscous damping as a fraction of critical damping at the middle position [1].
    total_pressure : float
        Nominal p1 + p2 used to size damping and end stops [Pa].
    step : float
        Integration step [s].
    force_law : "symbolic" or "python"
    """

    def __init__(self, active: tuple[int, ...], law: MuscleLaw, *, payload: float,
                 damping_ratio: float, total_pressure: float, step: float,
                 force_law: str = "symbolic") -> None:
        self.active = active
        self.law = law
        self.step_size = step
        n = self.n = len(active)
        specs = [JOINTS[i] for i in active]
        self.radius = np.array([law.sprocket_radius(s) for s in specs])
        self.tube_length = np.array([s.tube_length for s in specs])
        self.nominal_diameter = np.array([s.tube_diameter for s in specs])
        self.half_range = np.array([s.half_range for s in specs])
        stiffness = np.array([law.nominal_stiffness(s, total_pressure) for s in specs])
        inertia = np.array([axis_inertia(i, payload) for i in active])
        gravity = np.array([self._gravity_stiffness(i, payload) for i in active])
        self.damping = 2 * damping_ratio * np.sqrt((stiffness + gravity) * inertia)
        self.stop_stiffness = 20.0 * (stiffness + gravity)
        self._payload = payload

        self._sc = exu.SystemContainer()
        self._mbs = self._sc.AddSystem()
        self._tree = self._build_tree(payload)
        self._variables = self._make_variables()
        self._inputs = np.zeros((2 * n, _TUBE_FIELDS))  # the same inputs, for Python
        self._t0 = 0.0
        self._tau = 0.04
        if force_law == "symbolic":
            self._symbolic = self._symbolic_force()  # keep alive: it owns the expression tree
            self._mbs.SetObjectParameter(self._tree, "forceUserFunction", self._symbolic)
        elif force_law == "python":
            self._mbs.SetObjectParameter(self._tree, "forceUserFunction", self._python_force())
        else:
            raise ValueError(f"force_law must be 'symbolic' or 'python', got {force_law!r}")
        self._mbs.Assemble()
        self._settings = self._solver_settings(step)
        self._solver = exu.MainSolverExplicit()
        self._solver.InitializeSolver(self._mbs, self._settings)
        self._initial = self._mbs.systemData.GetSystemState(exu.ConfigurationType.Current)
        self._initial_state = self.get_state()

    # -- construction -------------------------------------------------------------------
    @staticmethod
    def _gravity_stiffness(index: int, payload: float) -> float:
        if JOINTS[index].axis == "z":
            return 0.0
        origin = joint_positions()[index]
        return float(sum(m * GRAVITY * (origin[2] - c[2]) for m, c, _ in
                         link_bodies(payload)[index:]))

    def _link_groups(self, payload: float) -> list[list[tuple[float, FloatArray, FloatArray]]]:
        bodies = link_bodies(payload)  # 5 links + gripper
        groups = []
        for k, first in enumerate(self.active):
            last = self.active[k + 1] if k + 1 < self.n else len(bodies)
            groups.append(bodies[first:last])
        return groups

    def _build_tree(self, payload: float) -> Any:
        positions = joint_positions()
        links = []
        previous = np.zeros(3)
        groups = self._link_groups(payload)
        for k, (index, group) in enumerate(zip(self.active, groups, strict=True)):
            origin = positions[index]
            joint_type = exu.JointType.RevoluteZ if JOINTS[index].axis == "z" else \
                exu.JointType.RevoluteY
            ht = np.eye(4)
            ht[:3, 3] = origin - previous
            links.append(TreeLink(linkInertia=_merged_inertia(group, origin), jointType=joint_type,
                                  jointHT=ht, parent=k - 1, graphicsDataList=[]))
            previous = origin
        return self._mbs.CreateKinematicTree(listOfTreeLinks=links,
                                             gravity=[0.0, 0.0, -GRAVITY], show=False)

    def _make_variables(self) -> dict[str, Any]:
        """Named symbolic inputs: ``t0`` and ``tau``, and per tube a vector of
        (p0, rate, t_ramp, p_ramp, target, diameter) (vectors stay below 8 entries, which
        exudyn-notes.md found to corrupt the heap)."""
        variables: dict[str, Any] = {"t0": esym.Real("t0", 0.0), "tau": esym.Real("tau", 0.04)}
        for k in range(2 * self.n):
            variables[f"tube{k}"] = esym.Vector(f"tube{k}", [0.0] * _TUBE_FIELDS)
        return variables

    def _symbolic_force(self) -> Any:
        v = self._variables
        law = self.law
        n = self.n
        recording = esym.GetRecording()
        esym.SetRecording(True)
        t = esym.Real("t", 0.0)
        item = esym.Real("itemNumber", 0)
        q = esym.Vector("q", [0.0] * n)
        q_t = esym.Vector("q_t", [0.0] * n)
        torques = []
        s = t - v["t0"]
        for i in range(n):
            r, length = float(self.radius[i]), float(self.tube_length[i])
            tension = []
            for k, sign in ((2 * i, 1.0), (2 * i + 1, -1.0)):
                u = v[f"tube{k}"]  # p0, rate, t_ramp, p_ramp, target, diameter
                ramp = u[0] + u[1] * s
                # min(.., 0): the unused branch must not overflow while s < t_ramp
                settle = u[4] + (u[3] - u[4]) * esym.exp(esym.min((u[2] - s) / v["tau"], 0.0))
                pressure = esym.IfThenElse(s < u[2], ramp, settle)
                eps = esym.min(esym.max(law.eps0 + sign * r / length * q[i], 0.0), law.eps_max)
                tension.append(pressure * u[5] * u[5]
                               * (law.a * (1.0 - eps) * (1.0 - eps) - law.b))
            limit = float(self.half_range[i]) + END_STOP_MARGIN
            stop = esym.max(q[i] - limit, 0.0) + esym.min(q[i] + limit, 0.0)
            torques.append(r * (tension[0] - tension[1]) - float(self.damping[i]) * q_t[i]
                           - float(self.stop_stiffness[i]) * stop)
        esym.SetRecording(recording)
        fn_dict = {"functionName": "softarmForce",
                   "argList": [self._mbs, t, item, q, q_t],
                   "argTypeList": ["MainSystem", "Real", "Index", "StdVector", "StdVector"],
                   "returnValue": esym.Vector(torques), "returnType": "StdVector"}
        function = esym.UserFunction()
        function.SetUserFunctionFromDict(self._mbs, fn_dict, "forceUserFunction", self._tree,
                                         "None")
        self._recorded = (t, item, q, q_t, torques)  # the expression tree must stay alive
        return function

    def _python_force(self) -> Callable[..., list[float]]:
        law, n = self.law, self.n
        r, length = self.radius, self.tube_length
        limit = self.half_range + END_STOP_MARGIN
        damping, stop_k = self.damping, self.stop_stiffness
        inputs = self._inputs

        def force(mbs: Any, t: float, itemNumber: int, q: Any, q_t: Any) -> list[float]:
            s = t - self._t0
            out = []
            for i in range(n):
                tension = []
                for k, sign in ((2 * i, 1.0), (2 * i + 1, -1.0)):
                    p0, rate, tr, pr, pt, d = inputs[k]
                    p = (p0 + rate * s if s < tr
                         else pt + (pr - pt) * math.exp(min((tr - s) / self._tau, 0.0)))
                    eps = min(max(law.eps0 + sign * r[i] / length[i] * q[i], 0.0), law.eps_max)
                    tension.append(p * d * d * (law.a * (1 - eps) ** 2 - law.b))
                stop = max(q[i] - limit[i], 0.0) + min(q[i] + limit[i], 0.0)
                out.append(r[i] * (tension[0] - tension[1]) - damping[i] * q_t[i]
                           - stop_k[i] * stop)
            return out

        return force

    @staticmethod
    def _solver_settings(step: float) -> Any:
        ss = exu.SimulationSettings()
        ss.timeIntegration.verboseMode = 0
        ss.timeIntegration.numberOfSteps = 1
        ss.timeIntegration.endTime = step
        ss.timeIntegration.solverType = exu.DynamicSolverType.RK44
        ss.timeIntegration.explicit.computeEndOfStepAccelerations = False  # ~20 % faster
        ss.solution.file.write = False  # never write ./solution/ files
        ss.solution.sensors.active = False
        return ss

    # -- stepping -----------------------------------------------------------------------
    def set_inputs(self, t0: float, segment: ValveSegment, diameters: FloatArray) -> None:
        """Set the valve path starting at ``t0`` [s] and the effective diameters (2n,) [m]."""
        inputs = self._inputs
        inputs[:, 0] = segment.p0
        inputs[:, 1] = segment.rate
        inputs[:, 2] = segment.t_ramp
        inputs[:, 3] = segment.p_ramp
        inputs[:, 4] = segment.target
        inputs[:, 5] = diameters
        self._t0 = t0
        v = self._variables
        v["t0"].SetValue(t0)
        if segment.tau != self._tau:
            self._tau = segment.tau
            v["tau"].SetValue(segment.tau)
        for k, row in enumerate(inputs.tolist()):
            v[f"tube{k}"].SetVector(row)

    def advance(self, t_end: float, steps: int) -> None:
        """Integrate to ``t_end`` [s] in ``steps`` fixed steps."""
        it = self._solver.it
        it.endTime = t_end
        it.numberOfSteps = steps
        self._solver.SolveSteps(self._mbs, self._settings)

    @property
    def q(self) -> FloatArray:
        return np.asarray(self._mbs.systemData.GetODE2Coordinates(), dtype=float)

    @property
    def dq(self) -> FloatArray:
        return np.asarray(self._mbs.systemData.GetODE2Coordinates_t(), dtype=float)

    @property
    def time(self) -> float:
        return float(self._solver.it.currentTime)

    # -- state --------------------------------------------------------------------------
    def get_state(self) -> dict[str, FloatArray]:
        current = self._mbs.systemData.GetSystemStateDict()
        return {"arm.q": np.array(current["ODE2Coords"], dtype=float),
                "arm.dq": np.array(current["ODE2Coords_t"], dtype=float),
                "arm.t": np.array([self.time]), "arm.payload": np.array([self._payload])}

    def set_state(self, state: dict[str, FloatArray]) -> None:
        """Restore a :meth:`get_state` snapshot, bit-exact."""
        self.set_payload(float(state["arm.payload"][0]))
        full = [list(x) for x in self._initial]
        full[0] = [float(x) for x in state["arm.q"]]
        full[1] = [float(x) for x in state["arm.dq"]]
        # Writing the current configuration and its time is bit-exact; re-initialising the
        # solver from the initial configuration (exudyn-notes.md) changed the next steps by
        # up to 1e-3 rad here.
        time = float(state["arm.t"][0])
        self._mbs.systemData.SetSystemState(full, exu.ConfigurationType.Current)
        self._mbs.systemData.SetTime(time, exu.ConfigurationType.Current)
        self._solver.it.currentTime = time

    def reset(self) -> None:
        self.set_state({**self._initial_state, "arm.payload": np.array([self._payload])})

    @property
    def payload(self) -> float:
        return self._payload

    def set_payload(self, mass: float) -> None:
        """Change the payload in the gripper [kg]; takes effect from the next step."""
        if mass == self._payload:
            return
        positions = joint_positions()
        inertias = [_merged_inertia(group, positions[index])
                    for index, group in zip(self.active, self._link_groups(mass), strict=True)]
        set_parameter = self._mbs.SetObjectParameter
        set_parameter(self._tree, "linkMasses", [b.mass for b in inertias])
        set_parameter(self._tree, "linkCOMs", exu.Vector3DList([list(b.com) for b in inertias]))
        set_parameter(self._tree, "linkInertiasCOM",
                      exu.Matrix3DList([b.InertiaCOM() for b in inertias]))
        self._payload = mass
