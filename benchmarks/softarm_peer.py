"""The SoftArm in exudyn against the same arm in MuJoCo, at equal accuracy.

Both simulators integrate the same arm (bodies, joints, gravity; the muscle law (6.2), the
damping and the end stops: ``peers/softarm_mujoco.py``) and are driven, period by period
(20 ms), by the same Python code the plant's ``step`` runs: 11-bit set-points of one
pressure programme (sines and steps that reach the valves' rate limit), the valve path,
hysteresis and creep. Noise is off. For every simulator, integrator and step size (0.25-20
ms) the benchmark measures the largest joint-angle error over 20 s against a reference
(exudyn RK67 at 0.1 ms, checked against MuJoCo RK4 at 0.05 ms) and the real-time factor
(simulated s per wall s, best of three rounds over every setting). At equal accuracy
(largest error <= 0.01 deg) it reports the fastest setting of each and the ratio
exudyn/MuJoCo, for 1, 3 and 5 joints, beside the plant itself at its defaults with every
effect and its devices (``SoftArmPlant``, as ``softarm_rtf.py`` runs it).

    python benchmarks/softarm_peer.py                 # full measurement (about 4 min)
    python benchmarks/softarm_peer.py --plot docs/img/softarm-peer.png
    python benchmarks/softarm_peer.py --json          # figures as JSON
    python benchmarks/softarm_peer.py --short         # seconds-long correctness run (CI)
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any, TypeAlias

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from peers.softarm_mujoco import MujocoArm

from handeye_plants.softarm import SoftArmPlant
from handeye_plants.softarm.model import ArmModel
from handeye_plants.softarm.parameters import ACTIVE_BY_COUNT, MuscleLaw
from handeye_plants.softarm.rubber import RubberEffects, RubberState
from handeye_plants.softarm.valves import ValveSegment
from handeye_plants.valve_grid import quantise

PERIOD = 0.02
SUPPLY, MEAN_PRESSURE, TAU, RATE_LIMIT, BITS = 6.0e5, 2.2e5, 0.04, 3.0e6, 11
TOLERANCE_DEG = 0.01
COMMON_STEP = 1.4e5  # [Pa]: each edge of the common-mode square wave moves both tubes
STEPS_PER_PERIOD = (80, 40, 20, 10, 5, 4, 3, 2, 1)  # 0.25 ms ... 20 ms
INTEGRATORS = {"exudyn": ("RK44", "RK67"), "mujoco": ("RK4", "Euler", "implicitfast")}
Model: TypeAlias = ArmModel | MujocoArm


def programme(joints: int, periods: int) -> np.ndarray:
    """Set-points [Pa], shape (periods, 2·joints): per joint a sine and a square wave of Δp
    = p1 − p2 that keep the joint inside its range, and a square wave that raises the pair's
    common pressure by 0.14 MPa and lowers it again: each edge moves both tubes more than
    the valves follow without their rate limit (rate limit · time constant = 0.12 MPa), so
    the ramps are exercised. The first common-mode edge comes at 0.5 s for joint 1, later
    for the others."""
    t = np.arange(periods)[:, None] * PERIOD
    j = np.arange(joints)[None, :]
    dp = 1.0e5 * np.sin(t * (0.7 + 0.45 * j)) + 0.6e5 * np.sign(
        np.sin(2 * np.pi * t / (3.0 + 0.7 * j)))
    common = COMMON_STEP * (np.sin(2 * np.pi * (t + 1.5) / (4.0 + 0.9 * j)) < 0)
    pairs = np.stack([MEAN_PRESSURE + common + dp / 2, MEAN_PRESSURE + common - dp / 2],
                     axis=2)
    return quantise(pairs.reshape(periods, 2 * joints), SUPPLY, BITS)


def drive(model: Model, setpoints: np.ndarray, effects: RubberEffects | None = None
          ) -> tuple[np.ndarray, float]:
    """Run the programme as ``SoftArmPlant.step`` does (hysteresis and creep on unless
    ``effects`` say otherwise); joint angles (periods, n) [rad] at the end of every period
    and the wall time [s]."""
    n = model.n
    p = np.full(2 * n, MEAN_PRESSURE)
    rubber = RubberState(n, effects or RubberEffects())
    out = np.empty((len(setpoints), n))
    t = model.time
    start = time.perf_counter()
    for i, target in enumerate(setpoints):
        segment = ValveSegment.plan(p, target, TAU, RATE_LIMIT)
        q0 = model.q
        model.set_inputs(t, segment, rubber.diameters(model.nominal_diameter))
        t += PERIOD
        model.advance(t)
        q = out[i] = model.q
        p_end = segment.at(PERIOD)
        rubber.update(q - q0, 0.5 * (p + p_end), SUPPLY, PERIOD)
        p = p_end
    return out, time.perf_counter() - start


def exudyn_arm(joints: int, step: float, integrator: str) -> ArmModel:
    return ArmModel(ACTIVE_BY_COUNT[joints], MuscleLaw(), payload=0.0, damping_ratio=0.3,
                    total_pressure=2 * MEAN_PRESSURE, step=step, integrator=integrator)


def make(simulator: str, joints: int, step: float, integrator: str) -> Model:
    arm = exudyn_arm(joints, step, integrator if simulator == "exudyn" else "RK67")
    return arm if simulator == "exudyn" else MujocoArm(arm, step=step, integrator=integrator)


def measure(simulator: str, joints: int, step: float, integrator: str, setpoints: np.ndarray,
            reference: np.ndarray) -> dict[str, Any]:
    """Largest error [deg] and real-time factor of one run of one setting (fresh model)."""
    model = make(simulator, joints, step, integrator)
    try:
        q, wall = drive(model, setpoints)
        error = float(np.degrees(np.max(np.abs(q - reference))))
    except FloatingPointError:  # a diverged explicit step
        wall, error = math.inf, math.inf
    finally:
        if isinstance(model, MujocoArm):
            model.close()
    return {"joints": joints, "simulator": simulator, "integrator": integrator,
            "step_ms": round(step * 1e3, 4), "max_error_deg": error,
            "rtf": round(len(setpoints) * PERIOD / wall, 1) if math.isfinite(wall) else 0.0}


def measure_all(joints: int, steps_per_period: Sequence[int], setpoints: np.ndarray,
                reference: np.ndarray, repeats: int) -> list[dict[str, Any]]:
    """Every setting, best of ``repeats`` rounds; each round runs every setting once, so a
    drift of the machine's speed (up to 2x over minutes on these VMs) hits all alike."""
    settings = [(sim, integrator, PERIOD / k) for sim, integrators in INTEGRATORS.items()
                for integrator in integrators for k in steps_per_period]
    best: list[dict[str, Any]] = []
    for round_ in range(repeats):
        for i, (sim, integrator, step) in enumerate(settings):
            if round_ and not math.isfinite(best[i]["max_error_deg"]):
                continue  # diverged once: the same again
            row = measure(sim, joints, step, integrator, setpoints, reference)
            if round_ == 0:
                best.append(row)
            elif row["rtf"] > best[i]["rtf"]:
                best[i] = row
    return best


def plant_rtf(joints: int, seconds: float, repeats: int) -> float:
    """The plant at its defaults, every effect and its devices on (as softarm_rtf.py)."""
    plant = SoftArmPlant(joints=joints)
    valves, robot = plant.devices.valves, plant.devices.robot
    assert valves is not None and robot is not None
    setpoints = programme(joints, round(seconds / PERIOD))
    best = math.inf
    with valves, robot:
        for _ in range(repeats):
            plant.reset(1)
            start = time.perf_counter()
            for target in setpoints:
                valves.set_pressures(target)
                robot.read_state()
                plant.step(PERIOD)
            best = min(best, time.perf_counter() - start)
    plant.close()
    return round(seconds / best, 1)


def fastest_within(rows: Sequence[dict[str, Any]], simulator: str) -> dict[str, Any] | None:
    ok = [r for r in rows if r["simulator"] == simulator and r["max_error_deg"] <= TOLERANCE_DEG]
    return max(ok, key=lambda r: r["rtf"]) if ok else None


def run(joint_counts: Sequence[int], seconds: float, steps_per_period: Sequence[int],
        repeats: int) -> dict[str, Any]:
    rows, summary, references = [], [], []
    for joints in joint_counts:
        setpoints = programme(joints, round(seconds / PERIOD))
        reference, _ = drive(exudyn_arm(joints, PERIOD / 200, "RK67"), setpoints)
        check = MujocoArm(exudyn_arm(joints, PERIOD / 200, "RK67"), step=PERIOD / 400)
        cross, _ = drive(check, setpoints)
        check.close()
        references.append({"joints": joints, "range_deg": round(float(np.degrees(
            np.max(np.abs(reference)))), 1), "mujoco_fine_vs_exudyn_fine_deg": float(
            np.degrees(np.max(np.abs(cross - reference))))})
        these = measure_all(joints, steps_per_period, setpoints, reference, repeats)
        rows += these
        exudyn, mujoco = fastest_within(these, "exudyn"), fastest_within(these, "mujoco")
        summary.append({
            "joints": joints, "exudyn": exudyn, "mujoco": mujoco,
            "ratio": round(exudyn["rtf"] / mujoco["rtf"], 2) if exudyn and mujoco else None,
            "plant_rtf_defaults": plant_rtf(joints, seconds, repeats)})
    return {"machine": f"{platform.machine()} {platform.processor() or ''}".strip(),
            "seconds": seconds, "period_s": PERIOD, "tolerance_deg": TOLERANCE_DEG,
            "references": references, "rows": rows, "equal_accuracy": summary}


def plot(result: dict[str, Any], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import NullFormatter

    counts = [s["joints"] for s in result["equal_accuracy"]]
    fig, axes = plt.subplots(1, len(counts), figsize=(4.2 * len(counts), 3.8), squeeze=False)
    colours = {"exudyn": "tab:blue", "mujoco": "tab:orange"}
    markers = {"RK44": "o", "RK67": "s", "RK4": "o", "Euler": "^", "implicitfast": "v"}
    for ax, joints in zip(axes[0], counts, strict=True):
        for sim, integrators in INTEGRATORS.items():
            for integrator in integrators:
                rows = [r for r in result["rows"] if r["joints"] == joints and r["simulator"]
                        == sim and r["integrator"] == integrator and math.isfinite(
                            r["max_error_deg"]) and r["max_error_deg"] < 90]
                ax.loglog([r["rtf"] for r in rows],
                          [max(r["max_error_deg"], 1e-9) for r in rows],
                          marker=markers[integrator], color=colours[sim],
                          label=f"{sim} {integrator}")
        ax.axhline(TOLERANCE_DEG, color="grey", ls="--", lw=1)
        ax.set_title(f"{joints} joint{'s' * (joints > 1)}")
        ax.set_xlabel("real-time factor [s/s]")
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.grid(True, which="both", alpha=0.3)
    axes[0][0].set_ylabel("largest joint-angle error over 20 s [deg]")
    axes[0][-1].legend(fontsize=7)
    fig.suptitle("SoftArm: accuracy against speed, exudyn and MuJoCo (steps 0.25-20 ms)")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)


def describe(setting: dict[str, Any] | None) -> str:
    if setting is None:
        return "none within tolerance"
    return (f"{setting['rtf']:7.1f}x ({setting['integrator']} {setting['step_ms']:g} ms, "
            f"{setting['max_error_deg']:.1e} deg)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--short", action="store_true", help="quick correctness run")
    parser.add_argument("--json", action="store_true", help="print the figures as JSON")
    parser.add_argument("--plot", type=Path, help="write the accuracy-speed plot (PNG)")
    args = parser.parse_args()
    short = ((1,), 1.0, (20, 4), 1)
    result = run(*short) if args.short else run((1, 3, 5), 20.0, STEPS_PER_PERIOD, 3)
    for reference in result["references"]:
        if not reference["mujoco_fine_vs_exudyn_fine_deg"] < 1e-4:
            raise SystemExit(f"the two models disagree at fine steps: {reference}")
    if args.plot:
        plot(result, args.plot)
    if args.json:
        print(json.dumps(result, indent=2))
        return
    print(f"SoftArm, exudyn against MuJoCo, {result['seconds']:g} s, 20 ms control, largest "
          f"error <= {TOLERANCE_DEG} deg" + (" (short run: not a measurement)" if args.short
                                             else ""))
    print(f"{'joints':>6}  {'exudyn':<36} {'MuJoCo':<36} {'ratio':>6} {'plant':>8}")
    for s in result["equal_accuracy"]:
        ratio = f"{s['ratio']:.2f}" if s["ratio"] is not None else "-"
        print(f"{s['joints']:>6}  {describe(s['exudyn']):<36} {describe(s['mujoco']):<36} "
              f"{ratio:>6} {s['plant_rtf_defaults']:>7.1f}x")


if __name__ == "__main__":
    main()
