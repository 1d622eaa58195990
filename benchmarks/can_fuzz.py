"""Fuzzing a running servo-valve unit, then checking it still works.

Random frames (every COB-ID, standard and extended, remote frames, every length 0-8) and,
on ``udp_multicast``, datagrams that are no CAN frame at all, are sent at a unit serving a
SoftArm joint; then SDO reads, the unit's heartbeat and a full lock-step PID run must work,
and the run must reproduce the in-process run of the same scenario exactly (the host's
NMT reset puts the unit and its plant back to their power-on state). Prints the rate,
the unit's counters of malformed, unexpected and undecodable frames, and the checks.

    python benchmarks/can_fuzz.py                 # 10⁵ frames and 10³ datagrams on
                                                  # udp_multicast, in a private network
                                                  # namespace (unshare -n; needs root)
    python benchmarks/can_fuzz.py --virtual       # 10⁵ frames on the in-process bus
    python benchmarks/can_fuzz.py --short         # 2000 frames, virtual (CI)

udp_multicast runs only inside the namespace this script makes (loopback, with a route
for 224.0.0.0/4): outside one its multicast groups would leave the machine.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path
from tempfile import TemporaryDirectory
from typing import Any

import can
import canopen
import numpy as np

from handeye_drivers.can import objects as od
from handeye_drivers.can.unit import ServoValveUnits
from handeye_hal.recording import load_log
from handeye_hal.runner import plant_seed, run_scenario
from handeye_hal.scenario import load_scenario
from handeye_plants.softarm import SoftArmPlant

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
GROUP, PORT = "239.74.163.2", 43113  # python-can's udp_multicast default port


def random_frames(rng: np.random.Generator, count: int) -> list[can.Message]:
    frames = []
    for _ in range(count):
        extended = bool(rng.random() < 0.2)
        cob = int(rng.integers(0, 2**29 if extended else 2**11))
        length = int(rng.integers(0, 9))
        remote = bool(rng.random() < 0.05)
        data = b"" if remote else bytes(rng.integers(0, 256, length).astype(np.uint8))
        frames.append(can.Message(arbitration_id=cob, is_extended_id=extended,
                                  is_remote_frame=remote, dlc=length, data=data))
    return frames


def send_garbage(count: int, rng: np.random.Generator) -> None:
    """Datagrams that are no python-can frame, to the udp_multicast group."""
    sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM, socket.IPPROTO_UDP)
    sender.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_TTL, 0)  # never routed
    sender.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_IF,
                      socket.inet_aton("127.0.0.1"))
    try:
        for _ in range(count):
            payload = bytes(rng.integers(0, 256, int(rng.integers(1, 64))).astype(np.uint8))
            sender.sendto(payload, (GROUP, PORT))
            time.sleep(0.0002)
    finally:
        sender.close()


def fuzz(interface: str, channel: str, frames: int, garbage: int, seed: int = 1
         ) -> dict[str, Any]:
    rng = np.random.default_rng(seed)
    plant = SoftArmPlant(joints=1)
    plant.reset(plant_seed(1))
    unit_bus = can.Bus(interface=interface, channel=channel)
    units = ServoValveUnits(plant, unit_bus, lockstep=True, period=0.02,
                            reset_seed=plant_seed(1))
    units.start()
    out: dict[str, Any] = {"interface": interface, "frames": frames, "datagrams": garbage}
    try:
        attacker = can.Bus(interface=interface, channel=channel)
        batch = random_frames(rng, frames)
        start = time.perf_counter()
        for k, message in enumerate(batch):
            attacker.send(message)
            if k % 200 == 199:
                time.sleep(0.002)  # let the unit's receive buffer drain (udp drops beyond)
        if garbage:
            send_garbage(garbage, rng)
        out["send_s"] = time.perf_counter() - start
        time.sleep(0.5)
        attacker.shutdown()
        out.update(units.summary())
        out["checks"] = checks(interface, channel)
    finally:
        units.close()
        unit_bus.shutdown()
        plant.close()
    return out


def checks(interface: str, channel: str) -> dict[str, bool]:
    """After the fuzz: SDO, heartbeat and a lock-step run reproducing the reference."""
    results: dict[str, bool] = {}
    network = canopen.Network()
    network.connect(interface=interface, channel=channel)
    heartbeats: list[bytes] = []
    network.subscribe(od.HEARTBEAT_BASE + 1, lambda cob, data, t: heartbeats.append(bytes(data)))
    node = network.add_node(1, od.load_od(1))
    try:
        results["sdo_read"] = node.sdo[0x1000].raw & 0xFFFF == od.PROFILE
        time.sleep(0.3)
        results["heartbeat"] = len(heartbeats) > 0
    finally:
        network.disconnect()
    overrides = ["duration=2.0", "recording.plots=false"] + [
        f"drivers.{i}.{k}={v}" for i in (0, 1)
        for k, v in (("interface", f'"{interface}"'), ("channel", f'"{channel}"'))]
    with TemporaryDirectory() as work:
        run_scenario(load_scenario(SCENARIOS / "softarm-sine-pid-can.toml", overrides),
                     Path(work) / "can", progress=False)
        run_scenario(load_scenario(SCENARIOS / "softarm-sine-pid.toml",
                                   ["duration=2.0", "recording.plots=false"]),
                     Path(work) / "ref", progress=False)
        a, b = load_log(Path(work) / "can"), load_log(Path(work) / "ref")
        results["lockstep_run"] = a.rows == b.rows == 100
        results["same_as_in_process"] = bool(np.allclose(a["q"], b["q"], atol=1e-12, rtol=0))
    return results


def in_namespace(args: argparse.Namespace) -> dict[str, Any]:
    """Run this script again inside a private network namespace, on udp_multicast."""
    if os.geteuid() != 0 or shutil.which("unshare") is None:
        raise SystemExit("udp_multicast fuzzing needs a private network namespace "
                         "(unshare -n, as root); use --virtual")
    command = (f"ip link set lo up && ip route add 224.0.0.0/4 dev lo && {sys.executable} "
               f"{__file__} --inside --frames {args.frames} --garbage {args.garbage}")
    result = subprocess.run(["unshare", "-n", "sh", "-c", command], capture_output=True,
                            text=True, check=False, timeout=900)
    if result.returncode != 0:
        raise SystemExit(f"the fuzz run in the namespace failed:\n{result.stderr}")
    return dict(json.loads(result.stdout.strip().splitlines()[-1]))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--short", action="store_true")
    parser.add_argument("--virtual", action="store_true", help="the in-process virtual bus")
    parser.add_argument("--inside", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--frames", type=int, default=100_000)
    parser.add_argument("--garbage", type=int, default=1000)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    if args.inside:  # already in the namespace: udp_multicast on loopback only
        print(json.dumps(fuzz("udp_multicast", GROUP, args.frames, args.garbage)))
        return
    if args.short or args.virtual:
        frames = 2000 if args.short else args.frames
        out = fuzz("virtual", "fuzz", frames, 0)
    else:
        out = in_namespace(args)
    if args.json:
        print(json.dumps(out, indent=2))
        return
    print(f"{out['frames']} random frames and {out['datagrams']} garbage datagrams on "
          f"{out['interface']}" + (" (short run: not a measurement)" if args.short else ""))
    print(f"  sent in {out['send_s']:.1f} s ({out['frames'] / out['send_s']:.0f} frames/s); "
          f"the unit counted {out['malformed']} malformed, {out['unexpected']} unexpected, "
          f"{out['undecodable']} undecodable; states {out['states']}")
    print("  afterwards: " + ", ".join(f"{k} {'ok' if v else 'FAILED'}"
                                       for k, v in out["checks"].items()))
    if not all(out["checks"].values()):
        raise SystemExit("the unit did not survive the fuzz")


if __name__ == "__main__":
    main()
