"""Real-time factor of the soft manipulator, beside PyElastica on the same rod.

The chambers follow a slow three-phase pressure programme (the bending direction turning,
100 kPa about 100 kPa) through the PressureValve interface at 20 ms control, all effects
on (chamber dynamics, 12-bit regulators, twist, payload 6 g, horizontal mount). Measured in
one run, simulated seconds per wall second:

* ``mechanics``: the exudyn plant, the camera never asked for a frame;
* ``with camera``: a 400 × 400 frame captured every tick (rendered at 20 Hz);
* ``with camera and matching``: and the ``template`` perceiver's motion on each new frame;
* ``pyelastica``: the same rod (30 elements, 10 µs position-Verlet steps, the chambers'
  rest curvature updated every 20 ms), the field's Cosserat-rod simulator.

    python benchmarks/softmanip_rtf.py           # full measurement
    python benchmarks/softmanip_rtf.py --short   # correctness run (CI)
    python benchmarks/softmanip_rtf.py --json
"""

from __future__ import annotations

import argparse
import json
import math
import time

import numpy as np

from handeye_perception.template import TemplatePerceiver
from handeye_plants.softmanip import SoftManipulatorPlant
from handeye_plants.softmanip.body import SoftBody
from handeye_plants.softmanip.peer import Rod

PERIOD = 0.02


def programme(t: float) -> np.ndarray:
    """Chamber set-points [Pa] at ``t`` [s]."""
    phase = 0.5 * t
    return 100e3 + 100e3 * np.cos([phase, phase - 2 * math.pi / 3, phase + 2 * math.pi / 3])


def plant_rtf(seconds: float, camera: bool, matching: bool) -> float:
    plant = SoftManipulatorPlant(mount_angle=math.pi / 2, payload=0.006)
    valves, cam = plant.devices.valves, plant.devices.camera
    assert valves is not None and cam is not None
    perceiver = TemplatePerceiver()
    with valves, cam:
        perceiver.reset(cam.intrinsics, np.random.default_rng(0))
        ticks = round(seconds / PERIOD)
        last = -1
        start = time.perf_counter()
        for k in range(ticks):
            valves.set_pressures(programme(k * PERIOD))
            valves.read_pressures()
            plant.step(PERIOD)
            if camera:
                frame = cam.capture()
                if matching and frame.sequence != last:
                    last = frame.sequence
                    perceiver.perceive(frame)
        wall = time.perf_counter() - start
    plant.close()
    return ticks * PERIOD / wall


def elastica_rtf(seconds: float) -> float:
    body = SoftBody()
    rod = Rod(body, payload=0.006, gravity=(0.0, 9.81, 0.0))
    rod.advance(0.001)  # compiles its kernels (numba) before the clock starts
    tau = 0.08  # the chambers' first-order response, as in the plant
    pressures = np.zeros(3)
    ticks = round(seconds / PERIOD)
    start = time.perf_counter()
    for k in range(ticks):
        target = programme(k * PERIOD)
        pressures = target + (pressures - target) * math.exp(-PERIOD / tau)
        rod.set_pressures(pressures)
        rod.advance(PERIOD)
    wall = time.perf_counter() - start
    if not np.all(np.isfinite(rod.tip)):
        raise SystemExit("the PyElastica rod diverged")
    return ticks * PERIOD / wall


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--short", action="store_true", help="quick correctness run")
    parser.add_argument("--json", action="store_true", help="print the figures as JSON")
    args = parser.parse_args()
    seconds, peer_seconds = (0.4, 0.04) if args.short else (20.0, 2.0)
    figures = {"mechanics": plant_rtf(seconds, camera=False, matching=False),
               "with_camera": plant_rtf(seconds, camera=True, matching=False),
               "with_camera_and_matching": plant_rtf(seconds, camera=True, matching=True),
               "pyelastica": elastica_rtf(peer_seconds)}
    if not all(v > 0 for v in figures.values()):
        raise SystemExit("benchmark produced no measurement")
    figures["mechanics_over_pyelastica"] = figures["mechanics"] / figures["pyelastica"]
    if args.json:
        print(json.dumps({k: round(v, 2) for k, v in figures.items()}, indent=2))
        return
    print("soft manipulator real-time factor, 20 ms control, all effects on"
          + (" (short run: not a measurement)" if args.short else ""))
    for key in ("mechanics", "with_camera", "with_camera_and_matching", "pyelastica"):
        print(f"  {key.replace('_', ' '):<28} {figures[key]:8.1f}x real time")
    print(f"  exudyn mechanics / PyElastica  {figures['mechanics_over_pyelastica']:8.1f}x")


if __name__ == "__main__":
    main()
