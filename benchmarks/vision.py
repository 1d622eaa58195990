"""Vision cost: render + detect on 480×512 frames, and the positioning loop against the plant.

1. Frames per second of rendering the eye-in-hand image (all lens effects) and finding
   the blob, and of the detection alone.
2. Ticks per second of the full positioning loop (plant, camera, vision, eye-in-hand
   network) against the plant stepping alone, same run.
3. Finding the train's light in a 768×512 colour frame of the train scene: the whole
   frame, a ±40 px square window, and the Gaussian table of seed 002 (σ = 5 px), each as
   a ratio against the whole frame (the paper: 18 s for a whole image, 80 ms windowed).

    python benchmarks/vision.py            # full
    python benchmarks/vision.py --short    # correctness only (CI)
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Callable
from pathlib import Path
from tempfile import TemporaryDirectory

import numpy as np

from handeye_hal.runner import run_scenario
from handeye_hal.scenario import load_scenario
from handeye_perception.moments import Blob, find_blob
from handeye_perception.window import GaussianWindow
from handeye_plants.oscar import OscarPlant, inverse_kinematics
from handeye_plants.scene import TrainScenePlant, world_to_pixel
from handeye_plants.scene.plant import HEIGHT, WIDTH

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
               "loop_over_plant": loop / plant_alone, **_train_light(frames)}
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


if __name__ == "__main__":
    main()
