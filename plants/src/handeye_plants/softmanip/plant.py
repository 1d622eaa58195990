"""The soft continuum manipulator of seed 003 with its tip camera over a LEGO scene.

A ϕ 13 × 67 mm silicone body with three pressure-regulated chambers
(:mod:`~handeye_plants.softmanip.body`), simulated in exudyn
(:mod:`~handeye_plants.softmanip.model`), looks through an endoscopic camera at its tip
(:mod:`~handeye_plants.softmanip.camera`) at a plane of LEGO bricks
(:mod:`~handeye_plants.softmanip.scene`) ``scene_distance`` beyond its resting tip. The
base frame has z along the body at rest, towards the scene; the mount's angle turns
gravity in it (0: hanging down, the paper's default; π/2: horizontal, its load
experiment). Scenario events change the payload (reached at ``payload_rate``, as water
pumped into the tip balloon), the mount and an external push on the body's middle.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from types import MappingProxyType
from typing import Annotated

import numpy as np

from handeye_hal.arrays import FloatArray
from handeye_hal.errors import ConfigError
from handeye_hal.plant import Adjustable, DeviceSet, Plant
from handeye_hal.signals import Signal
from handeye_hal.types import Frame
from handeye_hal.units import Kilograms, KilogramsPerSecond, Meters, Pascals, Radians, Seconds, Unit
from handeye_plants.rng_state import rng_from_words, rng_words
from handeye_plants.softmanip.body import SoftBody, chain_poses
from handeye_plants.softmanip.camera import FOCAL, LensEffects, TipCamera
from handeye_plants.softmanip.devices import FRAME_PERIOD, ChamberValves, TipCameraDevice
from handeye_plants.softmanip.model import GRAVITY, BodyModel, rest_angles
from handeye_plants.softmanip.scene import lego_scene

__all__ = ["SoftManipulatorPlant"]

PUSH_SEGMENT_FRACTION = 0.5
"""The external push acts on the link at this fraction of the body (its middle)."""


class SoftManipulatorPlant(Plant):
    """Seed 003's soft manipulator: three chambers, a tip camera, no joints or encoders.

    Parameters
    ----------
    mount_angle : float
        Angle between the body's axis and gravity [rad]: 0 hanging down, π/2 horizontal.
    payload : float
        Mass at the tip beyond the camera [kg] (the paper's balloon cap is 6 g).
    payload_rate : float
        How fast the payload follows a change [kg/s] (12.5 g in 1.5 s by default, the
        paper's water injection).
    max_pressure : float
        Highest chamber pressure [Pa] (one chamber at it bends the body ~95° hanging).
    valve_bits : int
        Resolution of the pressure regulators' set-points and readings.
    pressure_time_constant : float
        First-order response of a chamber's pressure [s].
    bending_stiffness : float
        EI of the body [N·m²].
    segments : int
        Rigid links of the pseudo-rigid-body chain.
    step : float
        Integration step [s].
    scene_distance : float
        From the resting tip to the scene plane [m].
    scene_seed : int
        Which LEGO scene (the scene is part of the world, not of a run's noise).
    twist, lighting, blur, noise : bool
        The body's twist with pressure, and the camera's effects.
    """

    truth_waits_for_step = True  # set-points act on the next step

    scene = frozenset({"project_view"})
    adjustable = MappingProxyType({
        "payload": Adjustable("kg", "mass at the tip, reached at payload_rate", 0.0, 0.03),
        "payload_rate": Adjustable("kg/s", "how fast the payload follows a change", 1e-4,
                                   1.0),
        "mount_angle": Adjustable("rad", "body axis to gravity: 0 down, π/2 horizontal",
                                  0.0, math.pi),
        "push_x": Adjustable("N", "external push on the body's middle along base x",
                             -0.3, 0.3),
        "push_y": Adjustable("N", "external push on the body's middle along base y",
                             -0.3, 0.3),
    })

    def __init__(self, *, mount_angle: Radians = 0.0, payload: Kilograms = 0.0,
                 payload_rate: KilogramsPerSecond = 0.0125 / 1.5,
                 max_pressure: Pascals = 300e3, valve_bits: int = 12,
                 pressure_time_constant: Seconds = 0.08,
                 bending_stiffness: Annotated[float, Unit("N*m^2")] = 6e-4,
                 segments: int = 8, step: Seconds = 0.005, scene_distance: Meters = 0.08,
                 scene_seed: int = 0, twist: bool = True, lighting: bool = True,
                 blur: bool = True, noise: bool = True) -> None:
        checks = (("payload_rate", payload_rate), ("max_pressure", max_pressure),
                  ("pressure_time_constant", pressure_time_constant),
                  ("bending_stiffness", bending_stiffness), ("step", step))
        for key, value in checks:
            if not value > 0:
                raise ConfigError(f"must be > 0, got {value}", path=key)
        for name in ("mount_angle", "payload"):
            quantity = self.adjustable[name]
            value = locals()[name]
            if not quantity.low <= value <= quantity.high:
                raise ConfigError(f"must be in [{quantity.low:g}, {quantity.high:g}] "
                                  f"{quantity.unit}, got {value}", path=name)
        if not 2 <= segments <= 20:
            raise ConfigError(f"must be in 2..20, got {segments}", path="segments")
        if not 4 <= valve_bits <= 16:
            raise ConfigError(f"must be in 4..16, got {valve_bits}", path="valve_bits")
        if not 0.01 <= scene_distance <= 0.3:
            raise ConfigError(f"must be in [0.01, 0.3] m, got {scene_distance}",
                              path="scene_distance")
        if step > 0.005:
            raise ConfigError(f"must be at most 0.005 s (at 0.01 s a full-pressure step is "
                              f"19 mm off the reference at the tip), got {step}", path="step")
        self.body = SoftBody(bending_stiffness=bending_stiffness, segments=segments)
        self.initial_mount, self.initial_payload = mount_angle, payload
        self.initial_rate, self.max_pressure = payload_rate, max_pressure
        self.valve_bits, self.tau = valve_bits, pressure_time_constant
        self.twist_on = twist
        self.effects = LensEffects(lighting=lighting, blur=blur, noise=noise)
        self.plane_z = self.body.length + scene_distance
        self.camera = TipCamera(lego_scene(scene_seed), self.plane_z, self.effects)
        self.model = BodyModel(self.body, step=step)
        self._devices = DeviceSet(valves=ChamberValves(self), camera=TipCameraDevice(self))
        self._initial_model = self.model.get_state()
        self._rests: dict[tuple[float, float], FloatArray] = {}
        self.reset(0)

    # -- the Plant interface ------------------------------------------------------------
    @property
    def time(self) -> float:
        return self._time

    @property
    def devices(self) -> DeviceSet:
        return self._devices

    @property
    def stochastic(self) -> bool:
        return self.effects.noise

    def reset(self, seed: int | None = None) -> None:
        self._rng = np.random.default_rng(seed)
        self._frame_seed = int(self._rng.integers(2**52))
        self.camera.seed_noise(np.random.default_rng((self._frame_seed, 2**40)))
        self._time = 0.0
        self.chamber_pressures = np.zeros(3)
        self._commanded = np.zeros(3)
        self.payload = self._payload_target = self.initial_payload
        self.payload_rate = self.initial_rate
        self.mount_angle = self.initial_mount
        self.push = np.zeros(2)
        self._apply_inputs(self.chamber_pressures)
        self.model.set_state(self._rest(), np.zeros(self.model.n), 0.0)
        self._frame: Frame | None = None
        self._pose: tuple[FloatArray, FloatArray] | None = None
        self._previous_centre = np.full(2, np.nan)  # the last frame's view centre [m]
        self._frame_motion = np.full(2, np.nan)
        self._last_sequence = -2

    def _rest(self) -> FloatArray:
        """The unactuated body's joint angles at rest under its mount and payload: a run
        starts there, as a real one starts with the robot hanging still (computed once per
        mount and payload, by letting it settle for 3 s)."""
        key = (self.mount_angle, self.payload)
        if key not in self._rests:
            state = self._initial_model
            self.model.set_state(state["angles"], state["velocities"], 0.0)
            for _ in range(150):
                self.model.advance(0.02)
            self._rests[key] = self.model.angles()
        return self._rests[key]

    def step(self, dt: float) -> None:
        """Advance ``dt`` [s]: the chambers' pressures approach their set-points (first
        order), the payload its target (at ``payload_rate``), and the body moves under the
        chambers' mean pressure over ``dt`` (one solver call per control period: the
        in-period path of a 80 ms response changes the tip by < 0.05 mm)."""
        decay = math.exp(-dt / self.tau)
        mean_weight = self.tau / dt * (1.0 - decay)  # mean of the exponential over dt
        gap = self.chamber_pressures - self._commanded
        towards = self._payload_target - self.payload
        self.payload += float(np.clip(towards, -self.payload_rate * dt, self.payload_rate * dt))
        self._apply_inputs(self._commanded + gap * mean_weight)
        self.model.advance(dt)
        self.chamber_pressures = self._commanded + gap * decay
        self._time += dt
        self._pose = None

    def get_state(self) -> dict[str, FloatArray]:
        return {**self.model.get_state(), "time": np.array([self._time]),
                "chambers": np.r_[self.chamber_pressures, self._commanded],
                "loads": np.r_[self.payload, self._payload_target, self.mount_angle,
                               self.push, self.payload_rate],
                "views": np.r_[self._previous_centre, self._frame_motion, self._last_sequence],
                "rng": rng_words(self._rng), "frame_seed": np.array([float(self._frame_seed)])}

    def set_state(self, state: Mapping[str, FloatArray]) -> None:
        self._time = float(state["time"][0])
        self.chamber_pressures = np.array(state["chambers"][:3], dtype=float)
        self._commanded = np.array(state["chambers"][3:], dtype=float)
        loads = np.asarray(state["loads"], dtype=float)
        self.payload, self._payload_target, self.mount_angle = (float(x) for x in loads[:3])
        self.push = loads[3:5].copy()
        self.payload_rate = float(loads[5])
        self._previous_centre = np.array(state["views"][:2], dtype=float)
        self._frame_motion = np.array(state["views"][2:4], dtype=float)
        self._last_sequence = int(state["views"][4])
        self._rng = rng_from_words(state["rng"])
        frame_seed = int(state["frame_seed"][0])
        if frame_seed != self._frame_seed:
            self._frame_seed = frame_seed
            self.camera.seed_noise(np.random.default_rng((frame_seed, 2**40)))
        self.model.set_state(state["angles"], state["velocities"],
                             float(state["model_time"][0]))
        self._apply_inputs(self.chamber_pressures)
        self._frame = None
        self._pose = None

    def signals(self) -> tuple[Signal, ...]:
        xyz = ("x", "y", "z")
        return (Signal("tip_position", "m", "the tip in the base frame", (3,), xyz),
                Signal("tip_axis", "1", "the tip's normal (the camera's optical axis)",
                       (3,), xyz),
                Signal("twist", "rad", "the body's twist, summed over its joints"),
                Signal("view_centre", "m", "the scene point at the image centre (NaN: "
                       "none)", (2,), ("x", "y")),
                Signal("view_distance", "m", "from the camera to the scene along its axis"),
                Signal("frame_motion", "px", "where the previous frame's centre point is "
                       "in the newest frame (the true image motion)", (2,), ("x", "y")),
                Signal("payload", "kg", "mass at the tip beyond the camera"))

    def truth(self) -> dict[str, FloatArray]:
        rotation, position = self.camera_pose()
        return {"tip_position": position, "tip_axis": rotation[:, 2],
                "twist": np.array(self.twist()), "view_centre": self.view_point((0.0, 0.0)),
                "view_distance": np.array(self._axis_distance(rotation, position)),
                "frame_motion": self._frame_motion.copy(), "payload": np.array(self.payload)}

    def poses(self) -> dict[str, FloatArray]:
        rotation, position = self.camera_pose()
        pose = np.eye(4)
        pose[:3, :3], pose[:3, 3] = rotation, position
        return {"camera": pose}

    def _adjust(self, name: str, value: float) -> None:
        if name == "payload":
            self._payload_target = value
        elif name == "payload_rate":
            self.payload_rate = value
        elif name == "mount_angle":
            self.mount_angle = value
        else:
            self.push[0 if name == "push_x" else 1] = value
        self._apply_inputs(self.chamber_pressures)

    # -- inputs ---------------------------------------------------------------------------
    def command_pressures(self, pressures: FloatArray) -> None:
        """New set-points of chambers 1-3 [Pa] (checked by the valve device)."""
        self._commanded = np.asarray(pressures, dtype=float).copy()

    def _apply_inputs(self, pressures: FloatArray) -> None:
        self.model.set_rest(rest_angles(self.body, pressures, self.twist_on),
                            self.body.elongation(pressures))
        self.model.set_payload(self.payload)
        self.model.set_gravity(GRAVITY * np.array([0.0, math.sin(self.mount_angle),
                                                   math.cos(self.mount_angle)]))
        segment = int(PUSH_SEGMENT_FRACTION * self.body.segments)
        self.model.set_push(segment, np.r_[self.push, 0.0])

    # -- geometry -------------------------------------------------------------------------
    def twist(self) -> float:
        """The body's twist, summed over its joints [rad] (the helices', the loads')."""
        return float(np.sum(self.model.angles()[2::3]))

    def camera_pose(self) -> tuple[FloatArray, FloatArray]:
        """(R (3, 3), p (3,)): the camera's axes (x right, y down, z forward) and position
        in the base frame [m]: the tip's frame."""
        if self._pose is None:  # computed once per state
            angles = self.model.angles().reshape(-1, 3)
            points, rotation = chain_poses(self.body, angles,
                                           self.body.elongation(self.chamber_pressures))
            self._pose = (rotation, points[-1])
        return self._pose[0].copy(), self._pose[1].copy()

    def body_points(self) -> FloatArray:
        """Base, joints and tip (segments + 2, 3) [m], for plots."""
        return chain_poses(self.body, self.model.angles().reshape(-1, 3),
                           self.body.elongation(self.chamber_pressures))[0]

    def view_point(self, pixel: tuple[float, float]) -> FloatArray:
        """The scene point (x, y) [m] seen at ``pixel`` [px from the image centre]; NaN
        where the ray misses the plane."""
        rotation, position = self.camera_pose()
        ray = rotation @ np.array([pixel[0] / FOCAL, pixel[1] / FOCAL, 1.0])
        t = (self.plane_z - position[2]) / ray[2] if ray[2] > 1e-9 else -1.0
        return position[:2] + t * ray[:2] if t > 0 else np.full(2, np.nan)

    def image_position(self, points: FloatArray) -> FloatArray:
        """Where scene points (K, 2) [m] appear (K, 2) [px from the image centre]; NaN for
        points behind the camera."""
        rotation, position = self.camera_pose()
        points = np.atleast_2d(np.asarray(points, dtype=float))
        world = np.c_[points, np.full(len(points), self.plane_z)] - position
        local = world @ rotation
        with np.errstate(divide="ignore", invalid="ignore"):
            pixels = FOCAL * local[:, :2] / local[:, 2:3]
        return np.where(local[:, 2:3] > 1e-9, pixels, np.nan)

    def _axis_distance(self, rotation: FloatArray, position: FloatArray) -> float:
        axis = rotation[:, 2]
        return (self.plane_z - position[2]) / axis[2] if axis[2] > 1e-9 else math.inf

    def frame(self) -> Frame:
        """The newest camera frame (rendered once per 50 ms frame period)."""
        sequence = math.floor(self._time / FRAME_PERIOD + 1e-9)
        if self._frame is None or self._frame.sequence != sequence:
            rotation, position = self.camera_pose()
            image = self.camera.render(rotation, position,
                                       np.random.default_rng((self._frame_seed, sequence)))
            if sequence != self._last_sequence:  # a new frame, not one rendered again
                follows = self._last_sequence == sequence - 1
                self._frame_motion = self.image_position(self._previous_centre)[0] \
                    if follows and np.all(np.isfinite(self._previous_centre)) \
                    else np.full(2, np.nan)
                self._previous_centre = self.view_point((0.0, 0.0))
                self._last_sequence = sequence
            self._frame = Frame(t=sequence * FRAME_PERIOD, image=image, sequence=sequence)
        return self._frame
