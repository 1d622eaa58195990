"""Vision cost: render + detect on 480×512 frames, and the positioning loop against the plant.

1. Frames per second of rendering the eye-in-hand image (all lens effects) and finding
   the blob, and of the detection alone.
2. Ticks per second of the full positioning loop (plant, camera, vision, eye-in-hand
   network) against the plant stepping alone, same run.
3. Finding the train's light in a 768×512 colour frame of the train scene: the whole
   frame, a ±40 px square window, and the Gaussian table of seed 002 (σ = 5 px), each as
   a ratio against the whole frame (the paper: 18 s for a whole image, 80 ms windowed).
4. The ``template`` perceiver on the soft manipulator's 400×400 frames (seed 003, eq. 6-7):
   its cost per frame searching the whole frame (the paper) and a ±60 px margin, and its
   error against the plant's true image motion when the camera also turns about its axis
   by 0-5° between frames (the paper: < 3 px below 5°).

    python benchmarks/vision.py            # full
    python benchmarks/vision.py --short    # correctness only (CI)
"""

from __future__ import annotations

import argparse
import json
import math
import time
from collections.abc import Callable
from pathlib import Path
from tempfile import TemporaryDirectory

import numpy as np

from handeye_hal.runner import run_scenario
from handeye_hal.scenario import load_scenario
from handeye_hal.types import Frame
from handeye_perception.moments import Blob, find_blob
from handeye_perception.template import TemplatePerceiver
from handeye_perception.window import GaussianWindow
from handeye_plants.oscar import OscarPlant, inverse_kinematics
from handeye_plants.scene import TrainScenePlant, world_to_pixel
from handeye_plants.scene.plant import HEIGHT, WIDTH
from handeye_plants.softmanip import SoftManipulatorPlant
from handeye_plants.softmanip.body import joint_rotation
from handeye_plants.softmanip.camera import FOCAL

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--short", action="store_true")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    frames = 50 if args.short else 2000
    plant = OscarPlant()
    plant.place_object(0.8, 0.0)
    plant.place_robot(inverse_kinematics([0.8, 0.02, 0.35]))
    start = time.perf_counter()
    for _ in range(frames):
        plant.adjust("object_radius", 0.025)  # forces a new render
        blob = find_blob(plant.frame())
    render_detect = frames / (time.perf_counter() - start)
    frame = plant.frame()
    start = time.perf_counter()
    for _ in range(frames):
        find_blob(frame)
    detect = frames / (time.perf_counter() - start)
    if not blob.visible:
        raise SystemExit("the benchmark scene shows no object")
    goals = 5 if args.short else 60
    ticks_plant = 0
    with TemporaryDirectory() as work:
        start = time.perf_counter()
        result = run_scenario(load_scenario(SCENARIOS / "oscar-positioning.toml",
                                            [f"task.goals={goals}", "recording.plots=false"]),
                              Path(work) / "run", progress=False)
        loop = result.ticks / (time.perf_counter() - start)
        ticks_plant = result.ticks
    start = time.perf_counter()
    for _ in range(ticks_plant):
        plant.step(0.04)
    plant_alone = ticks_plant / (time.perf_counter() - start)
    plant.close()
    figures = {"render_and_detect_fps": render_detect, "detect_fps": detect,
               "loop_ticks_per_s": loop, "plant_ticks_per_s": plant_alone,
               "loop_over_plant": loop / plant_alone, **_train_light(frames),
               **_template_matching(20 if args.short else 200)}
    if args.json:
        print(json.dumps(figures, indent=2))
        return
    print("eye-in-hand vision, 480×512" + (" (short run: not a measurement)" if args.short
                                            else ""))
    print(f"  render + detect {render_detect:8.0f} frames/s;  detect alone {detect:8.0f}/s")
    print(f"  positioning loop {loop:8.0f} ticks/s;  plant alone {plant_alone:8.0f} ticks/s "
          f"(ratio {loop / plant_alone:.3f})")
    print("train's light, 768×512 RGB")
    for name in ("whole", "square", "gaussian"):
        print(f"  {name:8s} {figures[f'light_{name}_fps']:8.0f} frames/s "
              f"({figures[f'light_{name}_over_whole']:6.1f}× the whole frame)")
    print("template matching, soft manipulator 400×400 RGB")
    print(f"  whole frame {figures['template_whole_ms']:6.2f} ms/frame; ±60 px "
          f"{figures['template_window_ms']:6.2f} ms/frame")
    for angle in ROLLS:
        print(f"  turned {angle:.0f}° between frames: error "
              f"{figures[f'template_error_{angle:.0f}deg_px']:5.2f} px (max "
              f"{figures[f'template_error_{angle:.0f}deg_max_px']:5.2f}), lost "
              f"{100 * figures[f'template_lost_{angle:.0f}deg']:3.0f} %")


def _train_light(frames: int) -> dict[str, float]:
    """Frames per second of each way of finding the waggon's light, same frame."""
    scene = TrainScenePlant(lamp=False)
    frame = scene.frame()
    centre = np.array([WIDTH / 2, HEIGHT / 2])
    truth = world_to_pixel(scene.track.position(scene.s))[0] - centre
    expected = truth + np.array([2.0, -1.5])  # a prediction a little off
    table = GaussianWindow(5.0, 600, np.random.default_rng(0))
    ways: dict[str, Callable[[], Blob]] = {
        "whole": lambda: find_blob(frame, channel=0),
        "square": lambda: find_blob(frame, channel=0,
                                    window=(float(expected[0]), float(expected[1]), 40)),
        "gaussian": lambda: table.find(frame, expected, channel=0),
    }
    out: dict[str, float] = {}
    for name, find in ways.items():
        start = time.perf_counter()
        for _ in range(frames):
            blob = find()
        out[f"light_{name}_fps"] = frames / (time.perf_counter() - start)
        if not blob.visible or np.hypot(blob.x - truth[0], blob.y - truth[1]) > 1.5:
            raise SystemExit(f"the {name} search missed the light: {blob}")
    scene.close()
    for name in ways:
        out[f"light_{name}_over_whole"] = out[f"light_{name}_fps"] / out["light_whole_fps"]
    return out


ROLLS = (0.0, 1.0, 3.0, 5.0)


def _template_matching(pairs: int) -> dict[str, float]:
    """Cost and error of the template perceiver on pairs of soft-manipulator frames: the
    second moved by a random bend of the body and turned about the optical axis."""
    plant = SoftManipulatorPlant()
    camera, intrinsics = plant.camera, plant.devices.camera.intrinsics  # type: ignore[union-attr]
    rng = np.random.default_rng(3)
    out: dict[str, float] = {}
    for angle in ROLLS:
        errors = []
        for _ in range(pairs):
            bend, wobble = rng.uniform(-0.25, 0.25, 2), rng.uniform(-0.01, 0.01, 2)
            rotation = joint_rotation(float(bend[0]), float(bend[1]), 0.0)
            position = np.array([*rng.uniform(-0.01, 0.01, 2), 0.066])
            turn = math.radians(angle) * rng.choice([-1.0, 1.0])
            second_rotation = rotation @ joint_rotation(float(wobble[0]), float(wobble[1]),
                                                        turn)
            second_position = position + np.r_[rng.uniform(-0.002, 0.002, 2), 0.0]
            first = camera.render(rotation, position, rng)
            second = camera.render(second_rotation, second_position, rng)
            centre = _plane_point(plant, rotation, position)
            truth = _pixel_of(plant, second_rotation, second_position, centre)
            perceiver = TemplatePerceiver()
            perceiver.reset(intrinsics, rng)
            perceiver.perceive(Frame(t=0.0, image=first, sequence=0))
            motion = perceiver.perceive(Frame(t=0.05, image=second, sequence=1))["motion"]
            found = np.all(np.isfinite(motion))
            errors.append(float(np.hypot(*(motion - truth))) if found else math.nan)
        errors_found = np.array(errors)[np.isfinite(errors)]
        out[f"template_error_{angle:.0f}deg_px"] = float(np.median(errors_found))
        out[f"template_error_{angle:.0f}deg_max_px"] = float(np.max(errors_found))
        out[f"template_lost_{angle:.0f}deg"] = float(np.mean(np.isnan(errors)))
    image = camera.render(np.eye(3), np.array([0.0, 0.0, 0.067]), rng)
    for name, search in (("whole", 0), ("window", 60)):
        perceiver = TemplatePerceiver(search=search)
        perceiver.reset(intrinsics, rng)
        start = time.perf_counter()
        for k in range(pairs):
            perceiver.perceive(Frame(t=0.05 * k, image=image, sequence=k))
        out[f"template_{name}_ms"] = 1e3 * (time.perf_counter() - start) / pairs
    plant.close()
    if out["template_error_5deg_px"] >= 3.0:
        raise SystemExit(f"template matching error {out['template_error_5deg_px']:.2f} px "
                         "at 5°: the paper's bound is 3 px")
    return out


def _plane_point(plant: SoftManipulatorPlant, rotation: np.ndarray, position: np.ndarray
                 ) -> np.ndarray:
    """The scene point on the optical axis of a camera pose."""
    axis = rotation[:, 2]
    return position[:2] + (plant.plane_z - position[2]) / axis[2] * axis[:2]


def _pixel_of(plant: SoftManipulatorPlant, rotation: np.ndarray, position: np.ndarray,
              point: np.ndarray) -> np.ndarray:
    """Where a scene point appears from a camera pose [px from the image centre]."""
    local = (np.r_[point, plant.plane_z] - position) @ rotation
    return FOCAL * local[:2] / local[2]


if __name__ == "__main__":
    main()
