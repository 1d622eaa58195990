"""The arm in exudyn: one kinematic tree, the muscle law as a user function, Runge-Kutta.

Modelling choices (measured in ``shared/design/exudyn-notes.md`` and
``docs/performance.md``): an ``ObjectKinematicTree`` with minimal joint coordinates and an
explicit Runge-Kutta method at a fixed step (RK67 at 5 ms by default);
the joint torques ``τ = r·(T1 − T2) − d·ω − (end stop)`` computed by an
``exudyn.symbolic`` user function evaluated in C++. Pressures follow the valve path of
:class:`~handeye_plants.softarm.valves.ValveSegment` *inside* the user function, and the
slow rubber states enter as effective diameters, both as named symbolic variables set once
per control period. Locked joints are not in the tree: the links they join are merged into
one rigid body.

A plain Python force callback with the same law is available (``force_law="python"``,
:mod:`handeye_plants.softarm.python_force`) as the benchmark's baseline.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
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
from handeye_plants.softarm.python_force import python_force
from handeye_plants.softarm.valves import ValveSegment

__all__ = ["ArmModel"]

exu: Any = _exudyn  # its bundled stubs do not match the runtime API
esym = exu.symbolic
GRAVITY = 9.81
_TUBE_FIELDS = 4
INTEGRATORS = {"RK67": exu.DynamicSolverType.RK67, "RK44": exu.DynamicSolverType.RK44}
"""Exudyn's fixed-step explicit integrators the arm offers. RK67 at 5 ms and RK44 at 1 ms
are both within 5e-4 deg of a 0.1 ms reference over 20 s (benchmarks/softarm_peer.py);
RK67 at 5 ms runs 1.6-2.1x faster (benchmarks/softarm_rtf.py)."""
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
    integrator : "RK67" or "RK44"
        Exudyn's explicit Runge-Kutta method of order 6 (7 stages) or 4; see
        ``INTEGRATORS``.
    """

    def __init__(self, active: tuple[int, ...], law: MuscleLaw, *, payload: float,
                 damping_ratio: float, total_pressure: float, step: float,
                 force_law: str = "symbolic", integrator: str = "RK67") -> None:
        if integrator not in INTEGRATORS:
            raise ValueError(f"integrator must be one of {sorted(INTEGRATORS)}, got "
                             f"{integrator!r}")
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
        self._input_reals = [real for k in range(2 * n) for real in self._variables[f"tube{k}"]]
        self._inputs = np.zeros((2 * n, _TUBE_FIELDS))  # the same inputs, for Python
        self._sent = self._inputs.ravel().tolist()  # the values the symbolic reals hold
        self._t0 = 0.0
        self._inv_tau = 25.0
        if force_law == "symbolic":
            self._symbolic = self._symbolic_force()  # keep alive: it owns the expression tree
            self._mbs.SetObjectParameter(self._tree, "forceUserFunction", self._symbolic)
        elif force_law == "python":
            self._mbs.SetObjectParameter(self._tree, "forceUserFunction", python_force(self))
        else:
            raise ValueError(f"force_law must be 'symbolic' or 'python', got {force_law!r}")
        self._mbs.Assemble()
        self._settings = self._solver_settings(step, INTEGRATORS[integrator])
        self._solver = exu.MainSolverExplicit()
        self._solver.InitializeSolver(self._mbs, self._settings)
        self._initial = self._mbs.systemData.GetSystemState(exu.ConfigurationType.Current)
        self._q = np.zeros(n)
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

    def link_inertias(self, payload: float) -> list[RigidBodyInertia]:
        """The rigid body each active joint moves (the links up to the next active joint
        merged), with COM and inertia relative to that joint's position at zero angles."""
        positions = joint_positions()
        return [_merged_inertia(group, positions[index])
                for index, group in zip(self.active, self._link_groups(payload), strict=True)]

    def _build_tree(self, payload: float) -> Any:
        positions = joint_positions()
        links = []
        previous = np.zeros(3)
        for k, (index, inertia) in enumerate(zip(self.active, self.link_inertias(payload),
                                                 strict=True)):
            origin = positions[index]
            joint_type = exu.JointType.RevoluteZ if JOINTS[index].axis == "z" else \
                exu.JointType.RevoluteY
            ht = np.eye(4)
            ht[:3, 3] = origin - previous
            links.append(TreeLink(linkInertia=inertia, jointType=joint_type,
                                  jointHT=ht, parent=k - 1, graphicsDataList=[]))
            previous = origin
        return self._mbs.CreateKinematicTree(listOfTreeLinks=links,
                                             gravity=[0.0, 0.0, -GRAVITY], show=False)

    def _make_variables(self) -> dict[str, Any]:
        """Named symbolic inputs: ``t0``, ``inv_tau`` and four per tube (see
        :meth:`set_inputs`). Named reals evaluate faster than indexing a symbolic vector
        (61× against 57× real time for 5 joints, measured here)."""
        variables: dict[str, Any] = {"t0": esym.Real("t0", 0.0),
                                     "inv_tau": esym.Real("inv_tau", 25.0)}
        for k in range(2 * self.n):
            variables[f"tube{k}"] = [esym.Real(f"tube{k}_{j}", 0.0) for j in range(_TUBE_FIELDS)]
        return variables

    def _symbolic_force(self) -> Any:
        """Record the joint torques as an expression tree evaluated in C++.

        Per tube the "force scale" F = p·D² [N] follows the valve path without a branch:
        ``F(s) = F_target + ΔF·exp(min((t_ramp − s)/τ, 0)) + R·min(s − t_ramp, 0)``, which is
        the ramp for s < t_ramp and the exponential approach after it. The tension is
        ``F·(a·w² − b)`` with ``w = 1 − ε`` clipped to the law's range.
        """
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
        w_low, w_mid = 1.0 - law.eps_max, 1.0 - law.eps0
        for i in range(n):
            x = float(self.radius[i] / self.tube_length[i]) * q[i]
            tension = []
            for k, w in ((2 * i, w_mid - x), (2 * i + 1, w_mid + x)):
                u = v[f"tube{k}"]  # F_target, ΔF, t_ramp, R
                scale = (u[0] + u[1] * esym.exp(esym.min((u[2] - s) * v["inv_tau"], 0.0))
                         + u[3] * esym.min(s - u[2], 0.0))
                w = esym.min(esym.max(w, w_low), 1.0)
                tension.append(scale * (law.a * w * w - law.b))
            limit = float(self.half_range[i]) + END_STOP_MARGIN
            stop = esym.max(q[i] - limit, 0.0) + esym.min(q[i] + limit, 0.0)
            torques.append(float(self.radius[i]) * (tension[0] - tension[1])
                           - float(self.damping[i]) * q_t[i]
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

    @staticmethod
    def _solver_settings(step: float, solver: Any) -> Any:
        ss = exu.SimulationSettings()
        ss.timeIntegration.verboseMode = 0
        ss.timeIntegration.numberOfSteps = 1
        ss.timeIntegration.endTime = step  # fixes the step size for every later SolveSteps
        ss.timeIntegration.automaticStepSize = False
        ss.timeIntegration.solverType = solver
        ss.timeIntegration.explicit.computeEndOfStepAccelerations = False  # ~20 % faster
        ss.solution.file.write = False  # never write ./solution/ files
        ss.solution.sensors.active = False
        return ss

    # -- stepping -----------------------------------------------------------------------
    def set_inputs(self, t0: float, segment: ValveSegment, diameters: FloatArray) -> None:
        """Set the valve path starting at ``t0`` [s] and the effective diameters (2n,) [m].

        Each tube gets (F_target, ΔF, t_ramp, R) = (p_target·D², (p_ramp − p_target)·D²,
        t_ramp, rate·D²), so the force law needs no diameter of its own.
        """
        d2 = diameters**2
        inputs = self._inputs
        inputs[:, 0] = segment.target * d2
        inputs[:, 1] = (segment.p_ramp - segment.target) * d2
        inputs[:, 2] = segment.t_ramp
        # R·min(s − t_ramp, 0) vanishes for t_ramp = 0: a constant 0 there saves a SetValue
        inputs[:, 3] = np.where(segment.t_ramp > 0, segment.rate, 0.0) * d2
        self._t0 = t0
        v = self._variables
        v["t0"].SetValue(t0)
        if 1.0 / segment.tau != self._inv_tau:
            self._inv_tau = 1.0 / segment.tau
            v["inv_tau"].SetValue(self._inv_tau)
        values = inputs.ravel().tolist()
        for real, value, sent in zip(self._input_reals, values, self._sent, strict=True):
            if value != sent:  # a SetValue costs about 0.4 us; t_ramp and R mostly repeat
                real.SetValue(value)
        self._sent = values

    def advance(self, t_end: float) -> None:
        """Integrate to ``t_end`` [s] in steps of ``step_size`` (the last one shortened to
        land on ``t_end``; exudyn keeps the step size it was initialised with)."""
        it = self._solver.it
        it.endTime = t_end
        self._solver.SolveSteps(self._mbs, self._settings)
        self._q = np.asarray(self._mbs.systemData.GetODE2Coordinates(), dtype=float)

    @property
    def q(self) -> FloatArray:
        """Joint angles [rad], shape (n,) (a read-only view; cached after each change)."""
        return self._q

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
        self._q = np.asarray(self._mbs.systemData.GetODE2Coordinates(), dtype=float)

    def reset(self) -> None:
        self.set_state({**self._initial_state, "arm.payload": np.array([self._payload])})

    @property
    def payload(self) -> float:
        return self._payload

    def set_payload(self, mass: float) -> None:
        """Change the payload in the gripper [kg]; takes effect from the next step."""
        if mass == self._payload:
            return
        inertias = self.link_inertias(mass)
        set_parameter = self._mbs.SetObjectParameter
        set_parameter(self._tree, "linkMasses", [b.mass for b in inertias])
        set_parameter(self._tree, "linkCOMs", exu.Vector3DList([list(b.com) for b in inertias]))
        set_parameter(self._tree, "linkInertiasCOM",
                      exu.Matrix3DList([b.InertiaCOM() for b in inertias]))
        self._payload = mass
