"""The train scene: a model train on a closed track, an overhead camera, a planar robot.

A horizontal 3 × 2 m workspace (seed 002, section 2.1) seen by a fixed colour camera
(768 × 512 px, a frame every 80 ms by default). The waggon carries a red bulb; the robot's
end effector a blue lamp (for hand-eye calibration, section 3.1). The lens has barrel
distortion, so that one linear image-to-workspace map is off by several centimetres at the
edges while a table of grid points is not. The robot is a planar manipulator with position
(x1, x2) [m] and orientation φ [rad], following interruptible set-points with bounded
velocity and acceleration, and an electromagnet (a ``Gripper``) that drops small objects:
pymunk decides whether a dropped object lands in the 3 × 5 cm waggon.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from types import MappingProxyType

import cv2
import numpy as np
import pymunk

from handeye_hal.arrays import FloatArray
from handeye_hal.devices import Camera, Gripper, Robot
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
from handeye_hal.units import MetersPerSecond, MetersPerSecond2, Seconds
from handeye_plants.oscar.trajectory import INTERRUPT, InterruptClock, TrajectoryGenerator
from handeye_plants.rng_state import rng_from_words, rng_words
from handeye_plants.scene.track import Track

__all__ = ["TrainScenePlant", "WORKSPACE"]

WORKSPACE = (3.0, 2.0)
WIDTH, HEIGHT = 768, 512
PIXEL = 0.0042
"""Workspace size of one pixel at the image centre [m] (assumed)."""
BARREL = -4.0e-7
"""Radial distortion of the overhead lens, r_d = r(1 + k r²), r in px (assumed)."""
WAGGON = (0.05, 0.03)
"""Waggon length and width [m]."""
DROP_TIME = 0.1
"""Fall time of a dropped object from the magnet to the waggon [s] (about 5 cm)."""
LOWER = np.array([0.0, 0.0, -math.pi])
UPPER = np.array([WORKSPACE[0], WORKSPACE[1], math.pi])


def world_to_pixel(xy: FloatArray) -> FloatArray:
    """Image position (N, 2) [px] of workspace points (N, 2) [m] (the camera model)."""
    p = np.atleast_2d(xy)
    u = (p[:, 0] - WORKSPACE[0] / 2) / PIXEL
    v = -(p[:, 1] - WORKSPACE[1] / 2) / PIXEL
    scale = 1 + BARREL * (u * u + v * v)
    return np.column_stack([WIDTH / 2 + u * scale, HEIGHT / 2 + v * scale])


class SceneRobot(Robot):
    """The planar manipulator: x1, x2 [m] and φ [rad], interruptible position set-points."""

    def __init__(self, plant: TrainScenePlant) -> None:
        super().__init__("train-scene.robot")
        self._plant = plant
        self._limits = JointLimits(LOWER, UPPER, np.array([plant.max_speed, plant.max_speed,
                                                           math.pi]))

    @property
    def joint_names(self) -> tuple[str, ...]:
        return ("x1", "x2", "phi")

    @property
    def joint_units(self) -> tuple[str, ...]:
        return ("m", "m", "rad")

    @property
    def joint_limits(self) -> JointLimits:
        return self._limits

    @property
    def command_modes(self) -> frozenset[CommandMode]:
        return frozenset({CommandMode.POSITION})

    def _read_state(self) -> JointState:
        g = self._plant.arm
        return JointState(t=self._plant.time, q=g.q.copy(), dq=g.dq.copy())

    def _command(self, command: JointCommand) -> None:
        self._plant.arm.set_target(command.values)


class SceneCamera(Camera):
    """The fixed overhead colour camera."""

    def __init__(self, plant: TrainScenePlant) -> None:
        super().__init__("train-scene.camera")
        self._plant = plant
        k = np.array([[1 / PIXEL, 0, WIDTH / 2], [0, 1 / PIXEL, HEIGHT / 2], [0, 0, 1.0]])
        self._intrinsics = CameraIntrinsics(width=WIDTH, height=HEIGHT, K=k,
                                            distortion=np.array([BARREL]),
                                            frame_period=plant.frame_period, channels=3)

    @property
    def intrinsics(self) -> CameraIntrinsics:
        return self._intrinsics

    def _capture(self) -> Frame:
        return self._plant.frame()


class Magnet(Gripper):
    """The electromagnet: on holds an object, off drops it."""

    def __init__(self, plant: TrainScenePlant) -> None:
        super().__init__("train-scene.magnet")
        self._plant = plant

    @property
    def active(self) -> bool:
        return self._plant.holding

    def _set_active(self, active: bool) -> None:
        if self._plant.holding and not active:
            self._plant.drop()
        self._plant.holding = active


class TrainScenePlant(Plant):
    """Model train, overhead camera and planar robot (seed 002).

    Parameters
    ----------
    speed : float
        Top speed of the train [m/s].
    normal_acceleration : float
        Largest normal acceleration of the train [m/s²].
    frame_period : float
        [s]
    measurement_noise : float
        Standard deviation of the blob position in the image [px].
    max_speed : float
        Largest speed of the robot [m/s].
    accel_time : float
        Time the robot needs to reach ``max_speed`` [s].
    lamp : bool
        Show the end effector's (blue) lamp.
    train_visible : bool
        Show the waggon's (red) bulb.
    """

    adjustable = MappingProxyType({
        "speed": Adjustable("m/s", "the train's top speed", 0.01, 3.0),
        "lamp": Adjustable("1", "show the end effector's lamp (1) or not (0)", 0.0, 1.0),
        "train_visible": Adjustable("1", "show the waggon's bulb (1) or not (0)", 0.0, 1.0),
    })

    def __init__(self, *, speed: MetersPerSecond = 0.4,
                 normal_acceleration: MetersPerSecond2 = 1.4, frame_period: Seconds = 0.08,
                 measurement_noise: float = 0.3, max_speed: MetersPerSecond = 1.5,
                 accel_time: Seconds = 0.3, lamp: bool = True,
                 train_visible: bool = True) -> None:
        for key, value in (("speed", speed), ("normal_acceleration", normal_acceleration),
                           ("frame_period", frame_period), ("max_speed", max_speed),
                           ("accel_time", accel_time)):
            if not value > 0:
                raise ConfigError(f"must be > 0, got {value}", path=key)
        if measurement_noise < 0:
            raise ConfigError("must be >= 0 px", path="measurement_noise")
        self.frame_period = frame_period
        self.noise = measurement_noise
        self.max_speed = max_speed
        self.accel_time = accel_time
        self._normal_acceleration = normal_acceleration
        self._initial = {"speed": speed, "lamp": lamp, "train_visible": train_visible}
        self._devices = DeviceSet(robot=SceneRobot(self), camera=SceneCamera(self),
                                  gripper=Magnet(self))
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
        return bool(self.noise > 0)

    def reset(self, seed: int | None = None) -> None:
        self._rng = np.random.default_rng(seed)
        # each frame's noise comes from its own stream (this seed, the frame's number), so a
        # frame is the same however often it is rendered, also after set_state
        self._frame_seed = int(self._rng.integers(2**52))
        self.track = Track(self._initial["speed"], self._normal_acceleration)
        self.s = 0.0
        self.lamp = bool(self._initial["lamp"])
        self.train_visible = bool(self._initial["train_visible"])
        self.arm = TrajectoryGenerator(np.array([1.5, 1.0, 0.0]),
                                       np.array([self.max_speed, self.max_speed, math.pi]),
                                       self.accel_time)
        self._clock = InterruptClock()
        self.holding = True
        self.drops: list[bool] = []
        self._frame: Frame | None = None

    def step(self, dt: float) -> None:
        for _ in range(self._clock.advance(dt)):
            self.arm.tick()
            self.s = self.track.advance(self.s, INTERRUPT, substeps=1)

    def get_state(self) -> dict[str, FloatArray]:
        return {**self.arm.get_state(),
                "train": np.array([self.s]), "time": self._clock.get_state(),
                "flags": np.array([self.lamp, self.train_visible, self.holding], dtype=float),
                "drops": np.array(self.drops, dtype=float), "rng": rng_words(self._rng),
                "frame_seed": np.array([float(self._frame_seed)])}

    def set_state(self, state: Mapping[str, FloatArray]) -> None:
        self.arm.set_state(state)
        self.s = float(state["train"][0])
        self._clock.set_state(state["time"])
        self.lamp, self.train_visible, self.holding = (bool(x) for x in state["flags"])
        self.drops = [bool(x) for x in state["drops"]]
        self._rng = rng_from_words(state["rng"])
        self._frame_seed = int(state["frame_seed"][0])
        self._frame = None

    def signals(self) -> tuple[Signal, ...]:
        xy = ("x", "y")
        return (Signal("train", "m", "the waggon's position", (2,), xy),
                Signal("train_velocity", "m/s", "the waggon's velocity", (2,), xy),
                Signal("end_effector", "m", "the hand's position", (2,), xy),
                Signal("top_speed", "m/s", "the train's top speed"),
                Signal("drops", "1", "objects dropped so far"),
                Signal("drops_in", "1", "of them, those that landed in the waggon"))

    def truth(self) -> dict[str, FloatArray]:
        heading = self.track.heading(self.s)
        speed = self.track.speed_at(self.s)
        return {"train": self.track.position(self.s),
                "train_velocity": speed * np.array([math.cos(heading), math.sin(heading)]),
                "end_effector": self.arm.q[:2].copy(),
                "top_speed": np.asarray(self.track.top_speed),
                "drops": np.asarray(float(len(self.drops))),
                "drops_in": np.asarray(float(sum(self.drops)))}

    def _adjust(self, name: str, value: float) -> None:
        if name == "speed":
            self.track = Track(value, self._normal_acceleration)
        elif name == "lamp":
            self.lamp = bool(value)
        else:
            self.train_visible = bool(value)
        self._frame = None

    # -- the scene ------------------------------------------------------------------------
    def drop(self) -> bool:
        """Release the object: does it land in the waggon? (pymunk point query)"""
        velocity = self.arm.dq[:2]
        landing = self.arm.q[:2] + velocity * DROP_TIME
        s_landing = self.track.advance(self.s, DROP_TIME)
        space = pymunk.Space()
        waggon = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        waggon.position = tuple(self.track.position(s_landing))
        waggon.angle = self.track.heading(s_landing)
        box = pymunk.Poly.create_box(waggon, WAGGON)
        space.add(waggon, box)
        inside = box.point_query(tuple(landing)).distance <= 0
        self.drops.append(bool(inside))
        return bool(inside)

    def frame(self) -> Frame:
        """The newest camera frame (red bulb on the waggon, blue lamp on the hand)."""
        sequence = math.floor(self.time / self.frame_period + 1e-9)
        if self._frame is None or self._frame.sequence != sequence:
            image = np.full((HEIGHT, WIDTH, 3), 15, dtype=np.uint8)
            exposure = sequence * self.frame_period
            spots = []
            noise = self._frame_noise(sequence)
            if self.train_visible:  # where the train was when the frame was exposed
                s = self.track.advance(self.s, exposure - self.time) \
                    if self.time > exposure else self.s
                spots.append((self.track.position(s), (255, 40, 40)))
            if self.lamp:
                spots.append((self.arm.q[:2], (40, 40, 255)))
            for position, colour in spots:  # lights add up where they overlap
                centre = world_to_pixel(position)[0] + self.noise * noise.standard_normal(2)
                shift = 4
                light = np.zeros_like(image)
                cv2.circle(light, tuple(round(c * (1 << shift)) for c in centre),
                           4 << shift, colour, -1, lineType=cv2.LINE_AA, shift=shift)
                image = np.asarray(cv2.add(image, light), dtype=np.uint8)
            image = np.asarray(cv2.GaussianBlur(image, (5, 5), 1.0), dtype=np.uint8)
            self._frame = Frame(t=exposure, image=image, sequence=sequence)
        return self._frame

    def _frame_noise(self, sequence: int) -> np.random.Generator:
        """The noise stream of frame ``sequence``."""
        return np.random.default_rng((self._frame_seed, sequence))
