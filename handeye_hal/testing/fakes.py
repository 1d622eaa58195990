"""Small, fast fakes of every device and a fake plant (the fake controllers are beside).

The fake plant ``fake-arm`` has first-order joints. Depending on its options it offers a
position/velocity-commanded robot, pressure valves (two per joint, agonist and antagonist,
whose difference sets the joint's target as in a pneumatic arm) and a camera that sees a
white disc moving with the first two joints. It is registered as a plug-in so the
quick-start and the conformance tests can use it like any other plant.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from handeye_hal.arrays import FloatArray
from handeye_hal.devices import Camera, Gripper, PressureValve, Robot
from handeye_hal.errors import ConfigError, SimulationDivergedError
from handeye_hal.plant import DeviceSet, Plant
from handeye_hal.signals import Signal
from handeye_hal.types import (
    CameraIntrinsics,
    CommandMode,
    Frame,
    JointCommand,
    JointLimits,
    JointState,
    PressureState,
    ValveState,
    ValveStatus,
)
from handeye_hal.units import Pascals, Radians, RadiansPerSecond, Seconds

__all__ = ["FakeArmPlant", "FakeCamera", "FakeGripper", "FakeRobot", "FakeValve"]


class _State:
    """Mutable state shared by the fake plant and its devices."""

    def __init__(self, n: int, channels: int) -> None:
        self.t = 0.0
        self.q = np.zeros(n)
        self.dq = np.zeros(n)
        self.target = np.zeros(n)
        self.velocity = np.zeros(n)
        self.acceleration = np.zeros(n)
        self.mode = CommandMode.POSITION
        self.p = np.zeros(channels)
        self.p_set = np.zeros(channels)
        self.gripper = False


MODES = (CommandMode.POSITION, CommandMode.VELOCITY, CommandMode.ACCELERATION)
"""The robot's command modes, in the order its saved state numbers them."""


class FakeRobot(Robot):
    """Joints of the fake plant; position, velocity and acceleration modes unless
    ``read_only``."""

    def __init__(self, state: _State, limits: JointLimits, *, read_only: bool,
                 noise: float, rng: np.random.Generator, name: str = "fake-arm.robot") -> None:
        super().__init__(name)
        self._state = state
        self._limits = limits
        self._read_only = read_only
        self._noise = noise
        self.rng = rng

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(f"j{i + 1}" for i in range(self._state.q.size))

    @property
    def joint_limits(self) -> JointLimits:
        return self._limits

    @property
    def command_modes(self) -> frozenset[CommandMode]:
        if self._read_only:
            return frozenset()
        return frozenset({CommandMode.POSITION, CommandMode.VELOCITY, CommandMode.ACCELERATION})

    def _read_state(self) -> JointState:
        noise = self._noise * self.rng.standard_normal(self._state.q.size) if self._noise else 0
        return JointState(t=self._state.t, q=self._state.q + noise, dq=self._state.dq.copy())

    def _command(self, command: JointCommand) -> None:
        self._state.mode = command.mode
        if command.mode is CommandMode.POSITION:
            self._state.target = command.values.copy()
        elif command.mode is CommandMode.VELOCITY:
            self._state.velocity = command.values.copy()
        else:
            self._state.acceleration = command.values.copy()


class FakeValve(PressureValve):
    """Pressure channels ``j<i>.agonist`` / ``j<i>.antagonist`` with first-order response."""

    def __init__(self, state: _State, *, supply: float, name: str = "fake-arm.valves") -> None:
        super().__init__(name)
        self._state = state
        self._supply = supply

    @property
    def channel_names(self) -> tuple[str, ...]:
        n = self._state.p.size // 2
        return tuple(f"j{i + 1}.{side}" for i in range(n) for side in ("agonist", "antagonist"))

    @property
    def pressure_range(self) -> tuple[float, float]:
        return (0.0, self._supply)

    @property
    def resolution_bits(self) -> int:
        return 11

    def _write_pressures(self, pressures: FloatArray) -> None:
        step = self._supply / 2047
        self._state.p_set = np.round(pressures / step) * step

    def _read_pressures(self) -> PressureState:
        return PressureState(t=self._state.t, p=self._state.p.copy())

    def _status(self) -> ValveStatus:
        return ValveStatus(state=ValveState.ACTIVE, clamped=(False,) * self._state.p.size)


class FakeCamera(Camera):
    """A grey camera seeing a white disc whose image position follows joints 1 and 2.

    At zero joint angles the disc is ``offset`` [px] from the image centre; turning joint
    1 (2) moves it in x (y), so a camera controller has something to correct. With
    ``senses_features`` each frame also carries the disc's exact centre and area
    (``Frame.features``, as a feature-sensing camera's).
    """

    RADIUS = 0.08
    """The disc's radius, a share of the image's width."""

    def __init__(self, state: _State, *, width: int = 80, height: int = 64,
                 frame_period: float = 0.04, offset: tuple[float, float] = (0.0, 0.0),
                 name: str = "fake-arm.camera", senses_features: bool = False) -> None:
        super().__init__(name)
        self._state = state
        self._offset = offset
        self._senses = senses_features
        f = 0.8 * width
        self._intrinsics = CameraIntrinsics(
            width=width, height=height,
            K=np.array([[f, 0, width / 2], [0, f, height / 2], [0, 0, 1.0]]),
            frame_period=frame_period,
        )
        self._yy, self._xx = np.mgrid[0:height, 0:width]

    @property
    def intrinsics(self) -> CameraIntrinsics:
        return self._intrinsics

    def blob_position(self) -> tuple[float, float]:
        """Where the disc appears [px] for the current joint angles."""
        k = self._intrinsics
        q = self._state.q
        x = k.K[0, 2] + self._offset[0] + k.K[0, 0] * math.tan(
            float(np.clip(q[0], -1.2, 1.2))) * 0.5
        y = k.K[1, 2] + self._offset[1] + k.K[1, 1] * math.tan(
            float(np.clip(q[1] if q.size > 1 else 0.0, -1.2, 1.2))) * 0.5
        return x, y

    def _capture(self) -> Frame:
        k = self._intrinsics
        sequence = math.floor(self._state.t / k.frame_period + 1e-9)
        x, y = self.blob_position()
        radius = self.RADIUS * k.width
        disc = (self._xx - x) ** 2 + (self._yy - y) ** 2 <= radius ** 2
        image = np.where(disc, 255, 0).astype(np.uint8)
        features = {"visible": 1.0, "centre": np.array([x - k.width / 2, y - k.height / 2]),
                    "area": math.pi * radius ** 2, "complete": 1.0} if self._senses else {}
        return Frame(t=sequence * k.frame_period, image=image, sequence=sequence,
                     features=features)


class FakeGripper(Gripper):
    """A switch; the fake plant only records it."""

    def __init__(self, state: _State, name: str = "fake-arm.gripper") -> None:
        super().__init__(name)
        self._state = state

    @property
    def active(self) -> bool:
        return self._state.gripper

    def _set_active(self, active: bool) -> None:
        self._state.gripper = active


class FakeArmPlant(Plant):
    """First-order joints: ``dq/dt = (target − q) / time_constant``.

    A position set-point is reached exactly (the joint comes to rest) once the joint is
    within ``rest_tolerance`` of it, as a real trajectory controller stops.

    Parameters
    ----------
    joints : int
        Number of joints.
    time_constant : float
        Joint time constant [s].
    joint_range : float
        Joints move in [-joint_range, joint_range] [rad].
    max_velocity : float
        Joint speed limit [rad/s].
    valves : bool
        Drive the joints through pressures instead of joint commands: the target is
        ``joint_range·(p_agonist − p_antagonist)/supply``, pressures follow their set-points
        with ``pressure_time_constant``.
    supply : float
        Supply pressure [Pa].
    pressure_time_constant : float
        [s]
    camera : bool
        Add a camera (80×64 px, 40 ms).
    camera_offset : (float, float)
        Where the camera's disc appears at zero joint angles [px from the image centre].
    camera_features : bool
        The camera also senses the disc's features (``Frame.features``).
    gripper : bool
        Add a gripper.
    noise : float
        Standard deviation of joint-position measurement noise [rad].
    rest_tolerance : float
        Distance from a position set-point at which a joint stops on it [rad].
    """

    truth_waits_for_step = True  # set-points act on the next step

    def __init__(self, *, joints: int = 2, time_constant: Seconds = 0.2,
                 joint_range: Radians = 1.5, max_velocity: RadiansPerSecond = 3.0,
                 valves: bool = False, supply: Pascals = 5e5,
                 pressure_time_constant: Seconds = 0.05, camera: bool = False,
                 camera_offset: tuple[float, float] = (0.0, 0.0),
                 camera_features: bool = False, gripper: bool = False,
                 noise: Radians = 0.0, rest_tolerance: Radians = 1e-4) -> None:
        if joints < 1:
            raise ConfigError(f"must be >= 1, got {joints}", path="joints")
        if joints > 64:
            raise ConfigError(f"must be at most 64, got {joints}", path="joints")
        for key, value in (("time_constant", time_constant), ("joint_range", joint_range),
                           ("supply", supply), ("max_velocity", max_velocity),
                           ("pressure_time_constant", pressure_time_constant)):
            if not value > 0:
                raise ConfigError(f"must be > 0, got {value}", path=key)
        if noise < 0:
            raise ConfigError(f"must be >= 0 rad, got {noise}", path="noise")
        self._tau = time_constant
        self._rest_tolerance = rest_tolerance
        self._tau_p = pressure_time_constant
        self._range = joint_range
        self._supply = supply
        self._uses_valves = valves
        self._state = _State(joints, 2 * joints if valves else 0)
        limits = JointLimits(np.full(joints, -joint_range), np.full(joints, joint_range),
                             np.full(joints, max_velocity))
        self._robot = FakeRobot(self._state, limits, read_only=valves, noise=noise,
                                rng=np.random.default_rng(0))
        self._devices = DeviceSet(
            robot=self._robot,
            valves=FakeValve(self._state, supply=supply) if valves else None,
            camera=FakeCamera(self._state, offset=camera_offset,
                              senses_features=camera_features) if camera else None,
            gripper=FakeGripper(self._state) if gripper else None,
        )

    @property
    def time(self) -> float:
        return self._state.t

    @property
    def devices(self) -> DeviceSet:
        return self._devices

    @property
    def stochastic(self) -> bool:
        return bool(self._robot._noise)

    def reset(self, seed: int | None = None) -> None:
        n, c = self._state.q.size, self._state.p.size
        fresh = _State(n, c)
        vars(self._state).update(vars(fresh))
        self._robot.rng = np.random.default_rng(seed)

    def step(self, dt: float) -> None:
        s = self._state
        if self._uses_valves:
            s.p += (s.p_set - s.p) * (1 - math.exp(-dt / self._tau_p))
            s.target = self._range * (s.p[0::2] - s.p[1::2]) / self._supply
        elif s.mode is CommandMode.VELOCITY:
            s.target = np.clip(s.q + s.velocity * self._tau, -self._range, self._range)
        elif s.mode is CommandMode.ACCELERATION:  # integrated exactly, stopped at the range
            q = s.q + s.dq * dt + 0.5 * s.acceleration * dt * dt
            s.dq = np.where(np.abs(q) < self._range, s.dq + s.acceleration * dt, 0.0)
            s.q = np.clip(q, -self._range, self._range)
            s.t += dt
            return
        previous = s.q.copy()
        s.q = s.q + (s.target - s.q) * (1 - math.exp(-dt / self._tau))
        if s.mode is CommandMode.POSITION and not self._uses_valves:
            arrived = np.abs(s.target - s.q) < self._rest_tolerance
            s.q = np.where(arrived, s.target, s.q)
        s.dq = (s.q - previous) / dt
        s.t += dt
        if not np.all(np.isfinite(s.q)):
            raise SimulationDivergedError(f"fake-arm state became non-finite at t = {s.t:.3f} s")

    def get_state(self) -> dict[str, FloatArray]:
        s = self._state
        return {"t": np.array([s.t]), "q": s.q.copy(), "dq": s.dq.copy(),
                "target": s.target.copy(), "velocity": s.velocity.copy(),
                "acceleration": s.acceleration.copy(), "p": s.p.copy(),
                "p_set": s.p_set.copy(), "mode": np.array([float(MODES.index(s.mode))])}

    def set_state(self, state: Mapping[str, FloatArray]) -> None:
        s = self._state
        s.t = float(state["t"][0])
        for key in ("q", "dq", "target", "velocity", "acceleration", "p", "p_set"):
            setattr(s, key, np.array(state[key], dtype=float))
        s.mode = MODES[int(state["mode"][0])]

    def signals(self) -> tuple[Signal, ...]:
        n = self._state.q.size
        return (Signal("q", "rad", "true joint positions", (n,),
                       tuple(f"j{i + 1}" for i in range(n))),)

    def truth(self) -> dict[str, FloatArray]:
        return {"q": self._state.q.copy()}
