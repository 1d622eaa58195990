"""A kinematic arm from its description (a DH table or a URDF), with cameras over a table.

Simmel's arm (thesis appendix E): any serial arm with revolute and prismatic joints, read
at start-up; the hand-held camera on a named link and up to two fixed cameras looking at
the table; the same scene as OSCAR's (one white disc on a dark table at z = 0, the base
frame's xy plane) and the same lens (:mod:`handeye_plants.oscar.camera`).

The joints of the description fall into three sets:

- ``controlled``: what the robot device exposes, moved by OSCAR's interruptible
  trajectory generator (set-points or accelerations, appendix C.3.1), each set-point
  reached with a fresh positioning error (uniform, ±``positioning_error``);
- ``level``: solved at every pose so that the hand camera looks straight down (its z axis
  along −z of the base), as OSCAR's joint 5 does (θ5 = π − θ2 − θ3), with twice the
  positioning error; a Gauss-Newton fit warm-started from the last pose;
- the rest, held at ``hold``'s values (0 where not given).

``camera`` chooses which camera is the rig's camera device: ``"hand"`` or a fixed one
(``"fixed1"``, ``"fixed2"``); each fixed camera is a position and the point it looks at.
The renderer draws the disc only (not the arm), as OSCAR's does.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from types import MappingProxyType
from typing import Annotated, Any

import numpy as np
from scipy.optimize import least_squares

from handeye_hal.arrays import FloatArray, as_vector
from handeye_hal.errors import ConfigError
from handeye_hal.plant import Adjustable, DeviceSet, Plant
from handeye_hal.signals import Signal
from handeye_hal.types import (
    Frame,
)
from handeye_hal.units import Meters, Radians, RadiansPerSecond, Seconds, Unit
from handeye_plants.arm.chain import Chain
from handeye_plants.arm.devices import FRAME_PERIOD, ArmCamera, ArmRobot
from handeye_plants.arm.dh import TABLES, load_dh
from handeye_plants.arm.frames import look_at, offset_pose
from handeye_plants.arm.urdf import load_urdf
from handeye_plants.oscar import camera as lens
from handeye_plants.oscar.trajectory import InterruptClock, TrajectoryGenerator
from handeye_plants.rng_state import rng_from_words, rng_words

__all__ = ["ArmPlant", "look_at"]  # look_at: re-exported for tests and users

LEVEL_TOLERANCE = 1e-6
"""Largest misalignment of the hand camera's axis from straight down the level joints may
leave [rad]; beyond it the plant refuses the pose (at home: the set-up)."""
REACH_TOLERANCE = 1e-4
"""Largest distance of a placed hand from the asked position [m]."""
LEVEL_ITERATIONS = 20
"""Most Gauss-Newton steps of the level joints' fit (two or three from the last pose)."""
DOWN = np.array([0.0, 0.0, -1.0])


def _table(dh: str) -> Path:
    """The DH table file ``dh`` names: a path, or the name of a shipped table (``oscar6``)."""
    path = Path(dh).expanduser()
    shipped = TABLES / f"{dh}.toml"
    return shipped if not path.exists() and shipped.is_file() else path


class ArmPlant(Plant):
    """A kinematic arm read from a DH table (``dh``) or a URDF (``urdf``).

    Parameters
    ----------
    dh, urdf : str
        The description, exactly one: a DH table file (:mod:`~handeye_plants.arm.dh`; or
        a shipped table's name, ``oscar6``) or a URDF path or ``package://`` URL
        (:mod:`~handeye_plants.arm.urdf`).
    tip : str
        The URDF link the chain ends at (default: the end of its longest path).
    controlled : list of str
        The joints the robot exposes (default: the first three).
    level : list of str
        Joints solved so that the hand camera looks straight down (none: they are held).
    hold : table
        Values of the other joints [rad or m] (0 where not given).
    home : list of float
        Start of the controlled joints [rad or m] (default: the middle of their range).
    lower, upper : list of float
        Ranges of the controlled joints (default: the description's, which must be finite).
    camera_link : str
        The link carrying the hand camera (default: the chain's last).
    camera_offset : (x, y, z) [m]; camera_rpy : (roll, pitch, yaw) [rad]
        The hand camera in its link's frame (its z axis is the optical axis).
    fixed_cameras : list of [x, y, z, x, y, z]
        Up to two fixed cameras, each its position and the point it looks at [m].
    camera : str
        The rig's camera device: "hand", "fixed1" or "fixed2".
    max_velocity, accel_time, max_acceleration, positioning_error, object_radius
        As OSCAR's (:class:`~handeye_plants.oscar.OscarPlant`), per controlled joint.
    tilt, offset, distortion, blur, noise, noise_level, exact_coverage
        The lens effects, as OSCAR's.
    """

    adjustable = MappingProxyType({
        "camera_rotation": Adjustable("rad", "the hand camera's turn about its axis",
                                      -math.pi, math.pi),
        "object_radius": Adjustable("m", "radius of the white disc", 0.002, 0.2),
    })

    scene = frozenset({"place_object", "place_robot", "place_hand", "render_view"})

    conformance = MappingProxyType({
        "dh": "oscar6", "controlled": ["joint1", "joint2", "joint3"], "level": ["joint5"],
        "lower": [-1.5, -1.5, 1.2], "upper": [1.5, 0.3, 3.4], "home": [0.0, -0.81, 2.84],
        "positioning_error_deg": 0.25, "fixed_cameras": [[1.2, 0.0, 1.0, 0.8, 0.0, 0.0]]})
    """The parameters the plant checker builds it with: OSCAR-6 from its DH table."""

    def __init__(self, *, dh: str = "", urdf: str = "", tip: str = "",
                 controlled: tuple[str, ...] = (), level: tuple[str, ...] = (),
                 hold: dict[str, float] | None = None, home: tuple[float, ...] = (),
                 lower: tuple[float, ...] = (), upper: tuple[float, ...] = (),
                 camera_link: str = "",
                 camera_offset: Annotated[tuple[float, float, float], Unit("m")] = (0, 0, 0),
                 camera_rpy: Annotated[tuple[float, float, float], Unit("rad")] = (0, 0, 0),
                 fixed_cameras: tuple[tuple[float, ...], ...] = (), camera: str = "hand",
                 max_velocity: RadiansPerSecond = 1.0, accel_time: Seconds = 0.2,
                 max_acceleration: float = 5.0, positioning_error: Radians = 0.0,
                 object_radius: Meters = 0.025, tilt: bool = True, offset: bool = True,
                 distortion: bool = True, blur: bool = True, noise: bool = True,
                 noise_level: float = 1.0, exact_coverage: bool = False) -> None:
        if bool(dh) == bool(urdf):
            raise ConfigError("give the arm's description: dh = 'TABLE.toml' or urdf = "
                              "'FILE.urdf' (or 'package://...'), exactly one")
        self.chain: Chain = load_dh(_table(dh)).chain() if dh else load_urdf(urdf, tip)
        for key, value in (("max_velocity", max_velocity), ("accel_time", accel_time),
                           ("max_acceleration", max_acceleration),
                           ("object_radius", object_radius)):
            if not value > 0:
                raise ConfigError(f"must be > 0, got {value}", path=key)
        if not 0 <= positioning_error < math.radians(5):
            raise ConfigError(f"must be in [0, 5°), got {positioning_error} rad",
                              path="positioning_error")
        self.max_velocity, self.accel_time = max_velocity, accel_time
        self.max_acceleration, self.positioning_error = max_acceleration, positioning_error
        self.initial_radius = object_radius
        self.effects = lens.LensEffects(tilt=tilt, offset=offset, distortion=distortion,
                                        blur=blur, noise=noise, noise_level=noise_level,
                                        exact_coverage=exact_coverage)
        self._split_joints(tuple(controlled), tuple(level), dict(hold or {}))
        self._ranges(lower, upper, home)
        links = self.chain.link_names
        if camera_link and camera_link not in links:
            raise ConfigError(f"{camera_link!r} is not a link of {self.chain.name} (links: "
                              f"{', '.join(links)})", path="camera_link")
        self._camera_index = links.index(camera_link) if camera_link else len(links) - 1
        self._in_link = offset_pose(np.array(camera_offset, dtype=float),
                             np.array(camera_rpy, dtype=float))
        self.fixed = self._fixed_cameras(fixed_cameras)
        if camera != "hand" and camera not in self.fixed:
            raise ConfigError(f"expected 'hand' or one of the fixed cameras "
                              f"({', '.join(self.fixed) or 'none given'}), got {camera!r}",
                              path="camera")
        self.camera_name = camera
        """The rig's camera: "hand", "fixed1" or "fixed2"."""
        self._devices = DeviceSet(robot=ArmRobot(self), camera=ArmCamera(self, camera))
        try:
            self.reset(0)
            self._check_level()
        except BaseException:
            self.close()  # refused: nothing left open
            raise

    # -- configuration ----------------------------------------------------------------------
    def _check_level(self) -> None:
        """Refuse level joints that cannot turn the camera straight down at home."""
        self._link_frames()  # solves them there, and refuses a pose they cannot level

    def _split_joints(self, controlled: tuple[str, ...], level: tuple[str, ...],
                      hold: dict[str, float]) -> None:
        names = self.chain.joint_names
        controlled = controlled or names[:3]
        for key, group in (("controlled", controlled), ("level", level), ("hold", hold)):
            unknown = [j for j in group if j not in names]
            if unknown:
                raise ConfigError(f"{', '.join(map(repr, unknown))} not a joint of "
                                  f"{self.chain.name} (joints: {', '.join(names)})", path=key)
        both = set(controlled) & set(level) | (set(controlled) | set(level)) & set(hold)
        if both or len(set(controlled)) < len(controlled) or len(set(level)) < len(level):
            raise ConfigError(f"a joint may be in one of controlled, level and hold only "
                              f"({', '.join(sorted(both)) or 'a repeat'})", path="controlled")
        for joint, value in hold.items():
            if isinstance(value, bool) or not isinstance(value, (int, float)) or \
                    not math.isfinite(value):
                raise ConfigError(f"expected a finite number, got {value!r}",
                                  path=f"hold.{joint}")
        prismatic = [j for j in level if self.chain.steps[[s.joint for s in self.chain.steps]
                                                          .index(j)].kind == "prismatic"]
        if prismatic:
            raise ConfigError(f"{', '.join(prismatic)} cannot turn the camera: level joints "
                              "must be revolute", path="level")
        self.controlled, self.level = tuple(controlled), tuple(level)
        self._control = np.array([names.index(j) for j in controlled])
        self._level = np.array([names.index(j) for j in level], dtype=int)
        self._held = np.zeros(len(names))
        for joint, value in hold.items():
            self._held[names.index(joint)] = float(value)

    def _ranges(self, lower: tuple[float, ...], upper: tuple[float, ...],
                home: tuple[float, ...]) -> None:
        n = len(self.controlled)
        self.lower = as_vector(lower, n, "lower") if lower else self.chain.lower[self._control]
        self.upper = as_vector(upper, n, "upper") if upper else self.chain.upper[self._control]
        if not np.all(np.isfinite(np.r_[self.lower, self.upper])):
            raise ConfigError(f"the controlled joints need finite ranges ({self.chain.name} "
                              "gives none for some); give lower and upper", path="lower")
        if np.any(self.lower >= self.upper):
            raise ConfigError("every controlled joint's lower end must be below its upper",
                              path="lower")
        self.home = as_vector(home, n, "home") if home else 0.5 * (self.lower + self.upper)
        if np.any(self.home < self.lower) or np.any(self.home > self.upper):
            raise ConfigError(f"home {self.home.tolist()} is outside the range "
                              f"[{self.lower.tolist()}, {self.upper.tolist()}]", path="home")

    def _fixed_cameras(self, specs: tuple[tuple[float, ...], ...]) -> dict[str, FloatArray]:
        if len(specs) > 2:
            raise ConfigError(f"at most two fixed cameras, got {len(specs)}",
                              path="fixed_cameras")
        poses = {}
        for i, spec in enumerate(specs):
            values = as_vector(spec, 6, f"fixed_cameras[{i}]")
            poses[f"fixed{i + 1}"] = look_at(values[:3], values[3:])
        return poses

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
        self._frame_seed = int(self._rng.integers(2**52))
        self.trajectory = self._generator(self.home.copy())
        self._error = np.zeros(len(self.controlled))
        self._level_error = np.zeros(self._level.size)
        self._level_values = self._held[self._level].copy()
        self._clock = InterruptClock()
        self.object = np.array([0.5, 0.0])
        self.object_radius = self.initial_radius
        self.camera_rotation = 0.0
        self._frames: dict[str, Frame] = {}
        self._cached: tuple[bytes, list[FloatArray]] | None = None

    def step(self, dt: float) -> None:
        interrupts = self._clock.advance(dt)
        if self.trajectory.commanded is not None:
            self.trajectory.integrate(dt)
            return
        for _ in range(interrupts):
            self.trajectory.tick()

    def get_state(self) -> dict[str, FloatArray]:
        return {**self.trajectory.get_state(), "error": self._error.copy(),
                "level": np.r_[self._level_values, self._level_error],
                "object": self.object.copy(),
                "scene": np.array([self.object_radius, self.camera_rotation]),
                "time": self._clock.get_state(), "rng": rng_words(self._rng),
                "frame_seed": np.array([float(self._frame_seed)])}

    def set_state(self, state: Mapping[str, FloatArray]) -> None:
        self.trajectory.set_state(state)
        self._error = np.array(state["error"], dtype=float)
        k = self._level.size
        self._level_values = np.array(state["level"][:k], dtype=float)
        self._level_error = np.array(state["level"][k:], dtype=float)
        self.object = np.array(state["object"], dtype=float)
        self.object_radius, self.camera_rotation = (float(x) for x in state["scene"])
        self._clock.set_state(state["time"])
        self._rng = rng_from_words(state["rng"])
        self._frame_seed = int(state["frame_seed"][0])
        self._frames, self._cached = {}, None

    def signals(self) -> tuple[Signal, ...]:
        xyz = ("x", "y", "z")
        return (Signal("q", "rad", "actual values of the controlled joints",
                       (len(self.controlled),), self.controlled),
                Signal("tool_position", "m", "the hand camera's position", (3,), xyz),
                Signal("object_position", "m", "the disc's centre on the table", (3,), xyz),
                Signal("object_in_image", "px", "where the disc's centre projects in the hand "
                       "camera, from the image centre", (2,), ("x", "y")))

    def truth(self) -> dict[str, FloatArray]:
        return {"q": self.trajectory.q.copy(), "tool_position": self.camera_pose()[:3, 3],
                "object_position": np.r_[self.object, 0.0],
                "object_in_image": np.array(self.object_in_image())}

    def poses(self) -> dict[str, FloatArray]:
        """Every link's frame (``link/<name>``, base to tip), the hand camera and the fixed
        cameras, in the base frame."""
        frames = self._link_frames()
        poses = {f"link/{name}": frame for name, frame in
                 zip(self.chain.link_names, frames, strict=True)}
        poses["camera"] = self._camera_from(frames)
        return poses | self.fixed

    def report(self) -> dict[str, Any]:
        return {"arm": self.chain.name, "joints": list(self.chain.joint_names),
                "controlled": list(self.controlled), "level": list(self.level)}

    def _adjust(self, name: str, value: float) -> None:
        if name == "camera_rotation":
            self.camera_rotation = value
        else:
            self.object_radius = value
        self._frames = {}

    # -- kinematics -----------------------------------------------------------------------
    def _full(self, controlled: FloatArray, level: FloatArray) -> FloatArray:
        q = self._held.copy()
        q[self._control] = controlled
        q[self._level] = level
        return q

    def _misalignment(self, level: FloatArray, controlled: FloatArray | None = None) -> float:
        """The angle [rad] between the hand camera's axis and straight down."""
        q = self.trajectory.q if controlled is None else controlled
        frames = self.chain.link_frames(self._full(q, level))
        axis = (frames[self._camera_index] @ self._in_link)[:3, 2]
        return float(math.acos(float(np.clip(-axis[2], -1.0, 1.0))))

    def _solve_level(self, controlled: FloatArray, level: FloatArray) -> FloatArray:
        """The level joints' values near ``level`` that turn the hand camera's axis
        straight down (Gauss-Newton on its angle to −z, the Jacobian from the joints' axes;
        a few iterations from the last pose's values)."""
        level = level.copy()
        for _ in range(LEVEL_ITERATIONS):
            frames, axes = self.chain.frames_and_axes(self._full(controlled, level))
            axis = (frames[self._camera_index] @ self._in_link)[:3, 2]
            residual = axis - DOWN
            if float(residual @ residual) < 1e-26:
                break
            jacobian = np.cross(axes[self._level], axis).T  # (3, k): d axis / d level
            level -= np.linalg.lstsq(jacobian, residual, rcond=None)[0]
        return level

    def _link_frames(self) -> list[FloatArray]:
        """Every link's frame (4, 4) for the actual joints (errors included), the level
        joints solved (once per pose: cached on the joints and the level joints' error)."""
        actual = self.trajectory.q  # the set-points' errors are in it
        key = actual.tobytes() + self._level_error.tobytes()
        if self._cached is not None and self._cached[0] == key:
            return self._cached[1]
        if self._level.size:
            self._level_values = self._solve_level(actual, self._level_values)
            off = self._misalignment(self._level_values, actual)
            if off > LEVEL_TOLERANCE:
                raise ConfigError(
                    f"the level joints {', '.join(self.level)} cannot turn the hand camera "
                    f"straight down at {', '.join(self.controlled)} = "
                    f"{np.round(actual, 4).tolist()} (off by {math.degrees(off):.2g}°); "
                    "narrow the controlled joints' ranges or choose other level joints")
        frames = self.chain.link_frames(self._full(actual, self._level_values
                                                   + self._level_error))
        self._cached = (key, frames)
        return frames

    def _camera_from(self, frames: list[FloatArray]) -> FloatArray:
        c, s = math.cos(self.camera_rotation), math.sin(self.camera_rotation)
        turn = np.eye(4)
        turn[:2, :2] = [[c, -s], [s, c]]
        return frames[self._camera_index] @ self._in_link @ turn

    def camera_pose(self, which: str = "hand") -> FloatArray:
        """``T_base_camera`` (4, 4) of the hand camera (its turn included) or a fixed one."""
        return self._camera_from(self._link_frames()) if which == "hand" else self.fixed[which]

    # -- what tasks and devices use ---------------------------------------------------------
    def set_target(self, target: FloatArray) -> None:
        """A new set-point for the controlled joints (reached with a fresh error)."""
        e = self.positioning_error
        self._error = self._rng.uniform(-e, e, len(self.controlled))
        self._level_error = self._rng.uniform(-2 * e, 2 * e, self._level.size)
        self.trajectory.set_target(np.clip(target + self._error, self.lower, self.upper))
        self._frames = {}

    def place_object(self, x: float, y: float) -> None:
        """Put the disc's centre at (x, y) on the table [m]."""
        self.object = np.array([x, y], dtype=float)
        self._frames = {}

    def place_robot(self, q: FloatArray, dq: FloatArray | None = None,
                    acceleration: FloatArray | None = None) -> None:
        """The controlled joints at ``q`` at once (a new start, exactly): at rest, or
        moving at ``dq`` under ``acceleration`` (acceleration mode) until commanded."""
        n = len(self.controlled)
        if acceleration is not None and dq is None:
            raise ConfigError("place_robot: an acceleration needs the start velocity dq too")
        self.trajectory = self._generator(np.clip(as_vector(q, n, "q"), self.lower,
                                                  self.upper))
        # the level joints keep their last set-point's error (as OSCAR's joint 5 does)
        self._error = np.zeros(n)
        if dq is not None:
            self.trajectory.dq = np.clip(as_vector(dq, n, "dq"), -self.max_velocity,
                                         self.max_velocity)
            self.trajectory.set_acceleration(np.zeros(n) if acceleration is None
                                             else as_vector(acceleration, n, "acceleration"))
        self._frames = {}

    def place_hand(self, position: FloatArray) -> None:
        """The arm at rest with the hand camera at ``position`` (3,) [m], looking straight
        down where level joints keep it so: the controlled joints from an inverse
        kinematics fit started at home (so every placement takes the same branch). The
        level joints keep their last set-point's error (as OSCAR's joint 5 does), so after
        a set-point the hand lies within that error of ``position``.

        Raises
        ------
        ValueError
            The position is out of reach (the fit ends more than 0.1 mm from it).
        """
        target = as_vector(position, 3, "position")
        n = len(self.controlled)
        start = np.r_[self.home, self._held[self._level]]

        def residual(x: FloatArray) -> FloatArray:
            frames = self.chain.link_frames(self._full(x[:n], x[n:]))
            camera = frames[self._camera_index] @ self._in_link
            down = camera[:3, 2] - DOWN if self._level.size else np.zeros(0)
            return np.r_[camera[:3, 3] - target, down]

        bounds = (np.r_[self.lower, np.full(self._level.size, -np.inf)],
                  np.r_[self.upper, np.full(self._level.size, np.inf)])
        fit = least_squares(residual, np.clip(start, *bounds), bounds=bounds, xtol=1e-12,
                            ftol=1e-12, gtol=1e-12)
        if np.linalg.norm(fit.fun) > REACH_TOLERANCE:
            tilt = math.degrees(2 * math.asin(min(1.0, np.linalg.norm(fit.fun[3:]) / 2)))
            raise ValueError(f"position {target.tolist()} m is out of the arm's reach "
                             f"(nearest {np.linalg.norm(fit.fun[:3]) * 1000:.1f} mm off, the "
                             f"camera {tilt:.2g}° from straight down)")
        self.place_robot(fit.x[:n])
        self._level_values = fit.x[n:]

    def _generator(self, q: FloatArray) -> TrajectoryGenerator:
        return TrajectoryGenerator(q, np.full(len(q), self.max_velocity), self.accel_time,
                                   lower=self.lower, upper=self.upper)

    def object_in_image(self) -> tuple[float, float]:
        """Where the object's centre projects in the hand camera, from the image centre
        [px] (truth)."""
        pose = self.camera_pose()
        point = (np.r_[self.object, 0.0] - pose[:3, 3]) @ pose[:3, :3]
        u, v = lens.project(point[None, :], self.effects)[0]
        return float(u - lens.WIDTH / 2), float(v - lens.HEIGHT / 2)

    def render_view(self) -> Frame:
        """The scene capability ``render_view``: the rig camera's view now."""
        return self.frame(self.camera_name)

    def frame(self, which: str = "hand") -> Frame:
        """The newest frame of camera ``which`` (rendered once per 40 ms frame period)."""
        sequence = math.floor(self.time / FRAME_PERIOD + 1e-9)
        cached = self._frames.get(which)
        if cached is None or cached.sequence != sequence:
            # each frame's noise from its own stream, as OSCAR's (the hand camera's is
            # OSCAR's stream: OSCAR from its DH table sees OSCAR's frames)
            noise = np.random.default_rng((self._frame_seed, sequence) if which == "hand" else
                                          (self._frame_seed, sequence, int(which[-1])))
            image = lens.render(self.camera_pose(which), self.object, self.object_radius,
                                self.effects, noise)
            cached = Frame(t=sequence * FRAME_PERIOD, image=image, sequence=sequence)
            self._frames[which] = cached
        return cached
