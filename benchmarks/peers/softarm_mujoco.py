"""The SoftArm's mechanics in MuJoCo: the peer of the exudyn ``ArmModel`` (benchmark only).

The same bodies (masses, centres of mass and inertias from
:meth:`ArmModel.link_inertias`), the same joint positions and axes, gravity, no contacts
and no MuJoCo joint limits; the joint torques of the muscle law, the damping and the end
stops come from the C callback in ``softarm_force.c``, compiled here with the system's C
compiler against MuJoCo's own headers and installed as ``mjcb_passive``, so no Python runs
inside a control period. It offers the methods of ``ArmModel`` that
:func:`drive` uses (``set_inputs``, ``advance``, ``q``, ``time``, ``nominal_diameter``), so
both simulators are driven by the same valve and rubber models.

MuJoCo is a benchmark and test extra, never a runtime dependency of the plant.
"""

from __future__ import annotations

import ctypes
import hashlib
import math
import os
import shutil
import subprocess
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from handeye_hal.arrays import FloatArray
from handeye_plants.softarm.model import END_STOP_MARGIN, GRAVITY, ArmModel
from handeye_plants.softarm.parameters import JOINTS, joint_positions
from handeye_plants.softarm.valves import ValveSegment

__all__ = ["INTEGRATORS", "MujocoArm"]

SOURCE = Path(__file__).with_name("softarm_force.c")
INTEGRATORS = {"RK4": mujoco.mjtIntegrator.mjINT_RK4,
               "Euler": mujoco.mjtIntegrator.mjINT_EULER,
               "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST}
"""MuJoCo's integrators the benchmark compares (MuJoCo's names)."""
_CALLBACK = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_void_p)


def _compile_callback() -> ctypes.CDLL:
    """Build ``softarm_force.c`` once per source version; a clear error without a compiler."""
    compiler = shutil.which("cc") or shutil.which("gcc")
    if compiler is None:
        raise RuntimeError("the MuJoCo peer needs a C compiler (cc or gcc) on PATH to build "
                           "its force callback; install one (Debian: apt install gcc)")
    include = Path(mujoco.__file__).parent / "include"
    source = SOURCE.read_bytes()
    digest = hashlib.sha256(source + mujoco.__version__.encode()).hexdigest()[:16]
    cache = Path.home() / ".cache" / "handeye-hal"  # per user: never load another's library
    cache.mkdir(mode=0o700, parents=True, exist_ok=True)
    info = cache.stat()
    if info.st_uid != os.getuid() or info.st_mode & 0o022:
        raise RuntimeError(f"{cache} must belong to you and not be writable by others")
    library = cache / f"softarm-force-{digest}.so"
    if not library.exists():
        partial = library.with_suffix(f".{os.getpid()}.tmp")
        built = subprocess.run([compiler, "-O2", "-shared", "-fPIC", f"-I{include}",
                                str(SOURCE), "-o", str(partial), "-lm"],
                               capture_output=True, text=True, check=False)
        if built.returncode != 0:
            raise RuntimeError(f"building {SOURCE.name} failed:\n{built.stderr}")
        partial.replace(library)  # atomic: concurrent builders never load a half-written file
    return ctypes.CDLL(str(library))


class MujocoArm:
    """MuJoCo model of the arm that ``arm`` (an exudyn :class:`ArmModel`) simulates.

    Parameters
    ----------
    arm : ArmModel
        Supplies every constant: active joints, law, damping, end stops, link inertias.
    step : float
        Largest integration step [s].
    integrator : "RK4", "Euler" or "implicitfast"
    """

    def __init__(self, arm: ArmModel, *, step: float, integrator: str = "RK4") -> None:
        self.active, self.n = arm.active, arm.n
        self.step_size = step
        self.nominal_diameter = arm.nominal_diameter
        self.model = mujoco.MjModel.from_xml_string(self._mjcf(arm, integrator))
        self.data = mujoco.MjData(self.model)
        self._lib = _compile_callback()
        self._set_constants(arm)
        self._inputs = np.ctypeslib.as_array((ctypes.c_double * (8 * self.n)).in_dll(
            self._lib, "inputs"))
        self._t0 = ctypes.c_double.in_dll(self._lib, "t0")
        self._inv_tau = ctypes.c_double.in_dll(self._lib, "inv_tau")
        # A C function pointer, not a Python thunk: MuJoCo calls it without the interpreter.
        # mjcb_passive is global to the process: one MujocoArm is live at a time.
        self._callback = ctypes.cast(self._lib.softarm_passive, _CALLBACK)
        mujoco.set_mjcb_passive(self._callback)
        # MuJoCo's default warning handler appends to ./MUJOCO_LOG.TXT; keep the messages
        # here instead (advance turns an instability into an exception anyway).
        self.warnings: list[str] = []
        self._previous_warning = mujoco.get_mju_user_warning()
        mujoco.set_mju_user_warning(self.warnings.append)

    def _mjcf(self, arm: ArmModel, integrator: str) -> str:
        if integrator not in INTEGRATORS:
            raise ValueError(f"integrator must be one of {sorted(INTEGRATORS)}, got "
                             f"{integrator!r}")
        positions = joint_positions()
        bodies, previous = [], np.zeros(3)
        for index, inertia in zip(self.active, arm.link_inertias(arm.payload), strict=True):
            origin = positions[index]
            i = inertia.InertiaCOM()
            full = " ".join(f"{v:.17g}" for v in (i[0, 0], i[1, 1], i[2, 2], i[0, 1], i[0, 2],
                                                  i[1, 2]))
            axis = "0 0 1" if JOINTS[index].axis == "z" else "0 1 0"
            pos = " ".join(f"{v:.17g}" for v in origin - previous)
            com = " ".join(f"{v:.17g}" for v in inertia.com)
            bodies.append(f'<body name="{JOINTS[index].name}" pos="{pos}">'
                          f'<joint type="hinge" axis="{axis}"/>'
                          f'<inertial pos="{com}" mass="{inertia.mass:.17g}" '
                          f'fullinertia="{full}"/>')
            previous = origin
        chain = "".join(bodies) + "</body>" * len(bodies)
        return (f'<mujoco><compiler angle="radian" inertiafromgeom="false"/>'
                f'<option timestep="{self.step_size}" integrator="{integrator}" '
                f'gravity="0 0 {-GRAVITY}"><flag contact="disable"/></option>'
                f"<worldbody>{chain}</worldbody></mujoco>")

    def _set_constants(self, arm: ArmModel) -> None:
        lib = self._lib

        def fill(name: str, values: Any) -> None:
            array = (ctypes.c_double * len(values)).in_dll(lib, name)
            array[:] = [float(v) for v in values]

        ctypes.c_int.in_dll(lib, "n_joints").value = self.n
        fill("ratio", arm.radius / arm.tube_length)
        fill("radius", arm.radius)
        fill("limit", arm.half_range + END_STOP_MARGIN)
        fill("damping", arm.damping)
        fill("stop_k", arm.stop_stiffness)
        law = arm.law
        fill("law", [law.a, law.b, 1.0 - law.eps_max, 1.0 - law.eps0])

    def set_inputs(self, t0: float, segment: ValveSegment, diameters: FloatArray) -> None:
        """As :meth:`ArmModel.set_inputs`: the valve path from ``t0`` [s], diameters (2n,)."""
        d2 = diameters**2
        inputs = self._inputs.reshape(2 * self.n, 4)
        inputs[:, 0] = segment.target * d2
        inputs[:, 1] = (segment.p_ramp - segment.target) * d2
        inputs[:, 2] = segment.t_ramp
        inputs[:, 3] = segment.rate * d2
        self._t0.value = t0
        self._inv_tau.value = 1.0 / segment.tau

    def advance(self, t_end: float) -> None:
        """Integrate to ``t_end`` [s] in equal steps no longer than ``step_size``."""
        span = t_end - self.data.time
        steps = max(1, math.ceil(span / self.step_size - 1e-9))
        self.model.opt.timestep = span / steps
        mujoco.mj_step(self.model, self.data, nstep=steps)
        # MuJoCo resets an unstable simulation to its initial state with a warning instead
        # of returning NaN: count that as divergence too
        unstable = self.data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number > 0
        if unstable or not np.all(np.isfinite(self.data.qpos)):
            raise FloatingPointError(f"MuJoCo diverged in the period ending at t = {t_end:.3f} s")

    @property
    def q(self) -> FloatArray:
        """Joint angles [rad], shape (n,)."""
        return self.data.qpos.copy()

    @property
    def time(self) -> float:
        return float(self.data.time)

    def close(self) -> None:
        mujoco.set_mjcb_passive(None)
        mujoco.set_mju_user_warning(self._previous_warning)

