"""The OSCAR-6 plant: a kinematic arm with an eye-in-hand camera over a table.

Joints 1-3 are commanded with interruptible position set-points (appendix C.3.1) or with
joint accelerations (chapter 5's time-to-contact controller); joint 5 keeps the camera
looking down; 4 and 6 are fixed. Each set-point is reached with a small
positioning error (figure 3.8: at most about 0.5°, worst on joint 5), drawn per set-point.
The scene holds one white disc on the table; tasks move it, move the arm to a start, turn
the camera in the hand or change the object's size.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from types import MappingProxyType
from typing import Literal

import numpy as np

from handeye_hal.arrays import FloatArray, as_vector
from handeye_hal.devices import Camera, Robot
from handeye_hal.errors import ConfigError
from handeye_hal.plant import Adjustable, DeviceSet, Plant
from handeye_hal.signals import Signal
from handeye_hal.types import (
    CameraIntrinsics,
    CommandMode,
    Frame,
    JointCommand,
    JointLimits,
    JointState,
)
from handeye_hal.units import Meters, Radians, RadiansPerSecond, Seconds
from handeye_plants.oscar import camera as lens
from handeye_plants.oscar.kinematics import (
    forward_kinematics,
    inverse_kinematics,
    link_frames,
    tool_pose,
)
from handeye_plants.oscar.trajectory import InterruptClock, TrajectoryGenerator
from handeye_plants.rng_state import rng_from_words, rng_words

__all__ = ["OscarPlant"]

LOWER = np.array([-1.5, -1.5, 1.2])
UPPER = np.array([1.5, 0.3, 3.4])
"""Joint limits of θ1-θ3 [rad] (assumed), elbow up: the upper arm raised (θ2 < 0) and the
forearm folded down (θ3 > π/2)."""
HOME = np.array([0.0, -0.81, 2.84])
"""Elbow up, the hand 0.4 m above the table at 0.8 m."""
FRAME_PERIOD = 0.04


class OscarRobot(Robot):
    """Joints θ1, θ2, θ3 with interruptible position set-points or accelerations.

    With the plant's ``altitude`` set (the ICANN-91 set-up), only θ1 and θ3 are exposed and
    the plant chooses θ2 so that the hand stays at that height.
    """

    def __init__(self, plant: OscarPlant) -> None:
        super().__init__("oscar.robot")
        self._plant = plant
        self._index = [0, 2] if plant.altitude else [0, 1, 2]
        n = len(self._index)
        self._limits = JointLimits(LOWER[self._index], UPPER[self._index],
                                   np.full(n, plant.max_velocity),
                                   np.full(n, plant.max_acceleration))

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(("j1", "j2", "j3")[i] for i in self._index)

    @property
    def joint_limits(self) -> JointLimits:
        return self._limits

    @property
    def command_modes(self) -> frozenset[CommandMode]:
        if self._plant.altitude:  # θ2 follows θ3 through set-points only
            return frozenset({CommandMode.POSITION})
        return frozenset({CommandMode.POSITION, CommandMode.ACCELERATION})

    def _read_state(self) -> JointState:
        p = self._plant
        return JointState(t=p.time, q=p.trajectory.q[self._index],
                          dq=p.trajectory.dq[self._index])

    def _command(self, command: JointCommand) -> None:
        values = command.values
        if command.mode is CommandMode.ACCELERATION:
            self._plant.trajectory.set_acceleration(values)
            return
        if self._plant.altitude:
            values = np.array([values[0], self._plant.shoulder_for(values[1]), values[1]])
        self._plant.set_target(values)


class OscarCamera(Camera):
    """The eye-in-hand camera (see :mod:`handeye_plants.oscar.camera`)."""

    def __init__(self, plant: OscarPlant) -> None:
        super().__init__("oscar.camera")
        self._plant = plant
        self._intrinsics = lens.intrinsics(FRAME_PERIOD)

    @property
    def intrinsics(self) -> CameraIntrinsics:
        return self._intrinsics

    def _capture(self) -> Frame:
        return self._plant.frame()


class OscarPlant(Plant):
    """OSCAR-6 with an eye-in-hand camera.

    Parameters
    ----------
    max_velocity : float
        Largest joint speed of the trajectory generator [rad/s].
    accel_time : float
        Constant acceleration/deceleration time [s].
    max_acceleration : float
        Largest joint acceleration a command may ask for [rad/s²].
    positioning_error : float
        Largest positioning error of joints 1-3 [rad]; joint 5's is twice this.
    object_radius : float
        Radius of the white disc [m].
    tilt, offset, distortion, blur, noise : bool
        Lens effects (section 3.1.2).
    noise_level : float
        Factor on the position noise (1: section 3.1.2's; thesis 5.6.1 goes up to 7).
    exact_coverage : bool
        Each pixel gets the disc's exact share of its area instead of OpenCV's
        anti-aliased fill (:mod:`~handeye_plants.oscar.camera`; for depth from the area's
        change, time to contact).
    altitude : float
        0 for the 3-D arm; a height [m] for the ICANN-91 set-up: the robot exposes θ1 and
        θ3 only, and θ2 keeps the hand at this height.
    sensor : "pixels" or "features"
        What the camera gives: rendered images, or (simmel's camera, thesis appendix E) no
        image but the disc's exact projected centre and area on each frame
        (``Frame.features``, read by the perceiver ``scene``; the lens effects and the
        position noise as for pixels; the image is a blank table). A declared condition of
        the rig; it costs no rendering.
    frame_edge : bool
        With ``sensor = "features"``: whether the sensor sees only what lies inside the
        image (the disc cut at its border); false: the whole disc however near (simmel's
        unbounded image plane; needs ``distortion = false``, whose polynomial holds within
        the image only).
    """

    adjustable = MappingProxyType({
        "camera_rotation": Adjustable("rad", "the camera's turn in the hand", -math.pi,
                                      math.pi),
        "object_radius": Adjustable("m", "radius of the white disc", 0.002, 0.2),
    })

    scene = frozenset({"place_object", "place_robot", "place_hand", "render_view"})

    def __init__(self, *, max_velocity: RadiansPerSecond = 1.0, accel_time: Seconds = 0.2,
                 max_acceleration: float = 5.0, positioning_error: Radians = math.radians(0.25),
                 object_radius: Meters = 0.025, tilt: bool = True, offset: bool = True,
                 distortion: bool = True, blur: bool = True, noise: bool = True,
                 noise_level: float = 1.0, exact_coverage: bool = False,
                 altitude: Meters = 0.0, sensor: Literal["pixels", "features"] = "pixels",
                 frame_edge: bool = True) -> None:
        for key, value in (("max_velocity", max_velocity), ("accel_time", accel_time),
                           ("max_acceleration", max_acceleration),
                           ("object_radius", object_radius)):
            if not value > 0:
                raise ConfigError(f"must be > 0, got {value}", path=key)
        if not 0 <= positioning_error < math.radians(5):
            raise ConfigError(f"must be in [0, 5°), got {positioning_error} rad",
                              path="positioning_error")
        if not 0 <= noise_level <= 20:
            raise ConfigError(f"must be in [0, 20], got {noise_level}", path="noise_level")
        if altitude < 0 or altitude > 0.8:
            raise ConfigError(f"must be 0 (3-D) or a height up to 0.8 m, got {altitude}",
                              path="altitude")
        if sensor not in ("pixels", "features"):
            raise ConfigError(f"expected 'pixels' or 'features', got {sensor!r}",
                              path="sensor")
        if not frame_edge and (sensor != "features" or distortion):
            raise ConfigError("a camera without a frame edge is a feature sensor without "
                              "distortion (its polynomial holds within the image only): set "
                              "sensor = 'features' and distortion = false", path="frame_edge")
        self.sensor, self.frame_edge = sensor, frame_edge
        self._blank = np.full((lens.HEIGHT, lens.WIDTH), lens.TABLE, dtype=np.uint8)
        self.altitude = altitude
        self.max_velocity = max_velocity
        self.max_acceleration = max_acceleration
        self.accel_time = accel_time
        self.positioning_error = positioning_error
        self.initial_radius = object_radius
        self.effects = lens.LensEffects(tilt=tilt, offset=offset, distortion=distortion,
                                        blur=blur, noise=noise, noise_level=noise_level,
                                        exact_coverage=exact_coverage)
        self._devices = DeviceSet(robot=OscarRobot(self), camera=OscarCamera(self))
        self.reset(0)

    # -- the Plant interface ------------------------------------------------------------
    @property
    def time(self) -> float:
        return self._clock.time

    @property
    def devices(self) -> DeviceSet:
        return self._devices

    @property
    def stochastic(self) -> bool:
        return bool(self.effects.noise or self.positioning_error > 0)

    def reset(self, seed: int | None = None) -> None:
        self._rng = np.random.default_rng(seed)
        # each frame's noise comes from its own stream (this seed, the frame's number), so a
        # frame is the same however often it is rendered, also after set_state
        self._frame_seed = int(self._rng.integers(2**52))
        home = HOME.copy()
        if self.altitude:  # the hand starts at the height it keeps
            home[1] = self.shoulder_for(home[2])
        self.trajectory = self._generator(home)
        self._error = np.zeros(3)
        self._error5 = 0.0
        self._clock = InterruptClock()
        self.object = np.array([0.8, 0.0])
        self.object_radius = self.initial_radius
        self.camera_rotation = 0.0
        self._frame: Frame | None = None

    def step(self, dt: float) -> None:
        interrupts = self._clock.advance(dt)
        if self.trajectory.commanded is not None:  # accelerations: exact over any dt
            self.trajectory.integrate(dt)
            return
        for _ in range(interrupts):
            self.trajectory.tick()

    def get_state(self) -> dict[str, FloatArray]:
        return {**self.trajectory.get_state(),
                "error": np.r_[self._error, self._error5], "object": self.object.copy(),
                "scene": np.array([self.object_radius, self.camera_rotation]),
                "time": self._clock.get_state(),
                "rng": rng_words(self._rng),
                "frame_seed": np.array([float(self._frame_seed)])}

    def set_state(self, state: Mapping[str, FloatArray]) -> None:
        self.trajectory.set_state(state)
        self._error, self._error5 = np.array(state["error"][:3]), float(state["error"][3])
        self.object = np.array(state["object"], dtype=float)
        self.object_radius, self.camera_rotation = (float(x) for x in state["scene"])
        self._clock.set_state(state["time"])
        self._rng = rng_from_words(state["rng"])
        self._frame_seed = int(state["frame_seed"][0])
        self._frame = None

    def signals(self) -> tuple[Signal, ...]:
        xyz = ("x", "y", "z")
        return (Signal("q", "rad", "actual angles of joints 1-3", (3,), ("j1", "j2", "j3")),
                Signal("tool_position", "m", "the hand's position (joint 5's error "
                       "included)", (3,), xyz),
                Signal("object_position", "m", "the disc's centre on the table", (3,), xyz),
                Signal("object_in_image", "px", "where the disc's centre projects, from the "
                       "image centre", (2,), ("x", "y")))

    def truth(self) -> dict[str, FloatArray]:
        return {"q": self.trajectory.q.copy(), "tool_position": self.tool_pose()[:3, 3],
                "object_position": np.r_[self.object, 0.0],
                "object_in_image": np.array(self.object_in_image())}

    def poses(self) -> dict[str, FloatArray]:
        """The tool, the camera and every link (``link/link1`` … ``link6``, for the live
        view's and run.mcap's drawing of the arm)."""
        # once: forward kinematics is most of a tick's recording
        frames = link_frames(self._joints())
        return {"tool": frames[-1], "camera": frames[-1] @ self._in_hand(),
                **{f"link/link{i}": frame for i, frame in enumerate(frames, 1)}}

    def _adjust(self, name: str, value: float) -> None:
        if name == "camera_rotation":
            self.camera_rotation = value
        else:
            self.object_radius = value
        self._frame = None

    # -- what tasks and devices use ---------------------------------------------------------
    def set_target(self, target: FloatArray) -> None:
        """A new set-point for θ1-θ3 (reached with a fresh positioning error)."""
        e = self.positioning_error
        self._error = self._rng.uniform(-e, e, 3)
        self._error5 = float(self._rng.uniform(-2 * e, 2 * e))
        self.trajectory.set_target(np.clip(target + self._error, LOWER, UPPER))

    def shoulder_for(self, q3: float) -> float:
        """θ2 [rad] that puts the hand at ``altitude`` for forearm angle ``q3`` (bisection)."""
        def height(q2: float) -> float:
            return float(tool_pose(np.array([0.0, q2, q3]))[2, 3]) - self.altitude

        low, high = LOWER[1], UPPER[1]
        if height(low) * height(high) > 0:  # unreachable: the nearest end
            return float(low if abs(height(low)) < abs(height(high)) else high)
        for _ in range(50):
            middle = 0.5 * (low + high)
            if height(low) * height(middle) <= 0:
                high = middle
            else:
                low = middle
        return 0.5 * (low + high)

    def place_object(self, x: float, y: float) -> None:
        """Put the disc's centre at (x, y) on the table [m]."""
        self.object = np.array([x, y], dtype=float)
        self._frame = None

    def place_robot(self, q: FloatArray, dq: FloatArray | None = None,
                    acceleration: FloatArray | None = None) -> None:
        """Move the arm to ``q`` (θ1-θ3) at once (a new start): at rest, or moving at ``dq``
        [rad/s] under ``acceleration`` [rad/s²] (acceleration mode) until commanded."""
        if acceleration is not None and dq is None:
            raise ConfigError("place_robot: an acceleration needs the start velocity dq too")
        if dq is not None and self.altitude:
            raise ConfigError("place_robot: the ICANN-91 set-up (altitude) starts at rest; "
                              "its θ2 follows θ3 through set-points only")
        self.trajectory = self._generator(np.clip(as_vector(q, 3, "q"), LOWER, UPPER))
        if dq is not None:
            self.trajectory.dq = np.clip(as_vector(dq, 3, "dq"), -self.max_velocity,
                                         self.max_velocity)
            self.trajectory.set_acceleration(np.zeros(3) if acceleration is None
                                             else as_vector(acceleration, 3, "acceleration"))
        self._frame = None

    def place_hand(self, position: FloatArray) -> None:
        """The arm at rest with the hand at ``position`` (3,) [m], the camera looking down
        (elbow up, :func:`~handeye_plants.oscar.kinematics.inverse_kinematics`).

        Raises
        ------
        ValueError
            The position is out of reach.
        """
        self.place_robot(inverse_kinematics(position))

    def _generator(self, q: FloatArray) -> TrajectoryGenerator:
        return TrajectoryGenerator(q, np.full(3, self.max_velocity), self.accel_time,
                                   lower=LOWER, upper=UPPER)

    def tool_pose(self) -> FloatArray:
        """``T_base_tool`` (4, 4) of the actual joints, joint 5's error included."""
        return forward_kinematics(self._joints())

    def _joints(self) -> FloatArray:
        """All six actual angles (6,) [rad]: joint 5 keeps the camera down, with its error."""
        q1, q2, q3 = self.trajectory.q
        return np.array([q1, q2, q3, 0.0, math.pi - q2 - q3 + self._error5, 0.0])

    def camera_pose(self) -> FloatArray:
        """``T_base_camera`` (4, 4): the tool pose turned by the camera's rotation in the hand."""
        return self.tool_pose() @ self._in_hand()

    def _in_hand(self) -> FloatArray:
        """``T_tool_camera`` (4, 4): the camera's rotation in the hand."""
        c, s = math.cos(self.camera_rotation), math.sin(self.camera_rotation)
        in_hand = np.eye(4)
        in_hand[:2, :2] = [[c, -s], [s, c]]
        return in_hand

    def object_in_image(self) -> tuple[float, float]:
        """Where the object's centre projects, relative to the image centre [px] (truth)."""
        pose = self.camera_pose()
        point = (np.r_[self.object, 0.0] - pose[:3, 3]) @ pose[:3, :3]
        u, v = lens.project(point[None, :], self.effects)[0]
        return float(u - lens.WIDTH / 2), float(v - lens.HEIGHT / 2)

    def render_view(self) -> Frame:
        """The scene capability ``render_view``: the camera's view now (:meth:`frame`)."""
        return self.frame()

    def frame(self) -> Frame:
        """The newest camera frame (rendered once per 40 ms frame period)."""
        sequence = math.floor(self.time / FRAME_PERIOD + 1e-9)
        if self._frame is None or self._frame.sequence != sequence:
            noise = self._frame_noise(sequence)
            if self.sensor == "features":
                features = lens.measure(self.camera_pose(), self.object, self.object_radius,
                                        self.effects, noise, self.frame_edge)
                self._frame = Frame(t=sequence * FRAME_PERIOD, image=self._blank,
                                    sequence=sequence, features=features)
            else:
                image = lens.render(self.camera_pose(), self.object, self.object_radius,
                                    self.effects, noise)
                self._frame = Frame(t=sequence * FRAME_PERIOD, image=image,
                                    sequence=sequence)
        return self._frame

    def _frame_noise(self, sequence: int) -> np.random.Generator:
        """The noise stream of frame ``sequence``."""
        return np.random.default_rng((self._frame_seed, sequence))
