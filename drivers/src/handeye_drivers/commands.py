"""``handeye valve ...``: serve the virtual servo-valve units, print their EDS."""

from __future__ import annotations

import argparse
import inspect
import logging
import signal
import sys
import threading
from typing import Any

from handeye_hal.errors import ConfigError, DeviceInitializationError, HandeyeError
from handeye_hal.params import bind_parameters
from handeye_hal.registry import default_registry

__all__ = ["register_valve"]

log = logging.getLogger(__name__)


def register_valve(subparsers: Any) -> None:
    valve = subparsers.add_parser("valve", help="virtual CANopen servo-valve units",
                                  description="Run or describe the virtual servo-valve units.")
    commands = valve.add_subparsers(dest="valve_command", metavar="COMMAND", required=True)
    serve = commands.add_parser(
        "serve", help="run the units with their plant until stopped (SIGINT/SIGTERM)",
        description="Run one CANopen servo-valve node per joint of a plant on a CAN bus.")
    serve.add_argument("--plant", default="softarm", help="registered plant (default softarm)")
    serve.add_argument("--joints", type=int, help="active joints, for plants with joints "
                                                  "(default 1)")
    serve.add_argument("--interface", required=True, help="python-can interface, e.g. "
                                                          "socketcan, virtual, udp_multicast")
    serve.add_argument("--channel", required=True, help="python-can channel, e.g. vcan0")
    serve.add_argument("--bitrate", type=int, default=1_000_000, help="bit/s (real buses)")
    serve.add_argument("--node-ids", type=int, nargs="+", help="node IDs (default 1..N)")
    serve.add_argument("--lockstep", action="store_true",
                       help="advance the plant one period per SYNC (default: own clock)")
    serve.add_argument("--period", type=float, default=0.02, help="plant period [s]")
    serve.add_argument("--seed", type=int, default=0,
                       help="scenario seed: the plant is seeded as `handeye run` seeds it, so "
                            "a lock-step run with the same seed reproduces the in-process run")
    serve.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                       help="plant parameter, e.g. --set payload=1.0 (TOML value)")
    serve.set_defaults(func=_serve)
    eds = commands.add_parser("eds", help="print the units' EDS file",
                              description="Print the EDS describing one servo-valve node.")
    eds.set_defaults(func=_eds)


def _eds(args: argparse.Namespace) -> int:
    from handeye_drivers.can.objects import eds_text

    sys.stdout.write(eds_text())  # as written: one line end at the end (CiA 306 readers)
    return 0


def _serve(args: argparse.Namespace) -> int:
    import can

    from handeye_drivers.can.unit import ServoValveUnits
    from handeye_hal.runner import plant_seed
    from handeye_hal.scenario import apply_overrides

    factory = default_registry.load("plants", args.plant)
    takes_joints = "joints" in inspect.signature(factory).parameters
    if args.joints is not None and not takes_joints:
        raise ConfigError(f"plant {args.plant!r} has no joints to choose; leave out --joints")
    values = apply_overrides({"joints": args.joints or 1} if takes_joints else {}, args.set)
    plant = factory(**bind_parameters(factory, values, path="plant"))
    plant.reset(plant_seed(args.seed))
    try:
        bus = can.Bus(interface=args.interface, channel=args.channel, bitrate=args.bitrate)
    except (can.CanError, OSError, ValueError, ImportError) as exc:
        plant.close()
        raise DeviceInitializationError(
            f"cannot open CAN bus {args.interface!r}/{args.channel!r}: {exc}") from exc
    stop = threading.Event()
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: stop.set())
    try:
        units = ServoValveUnits(plant, bus, node_ids=args.node_ids, lockstep=args.lockstep,
                                period=args.period, reset_seed=plant_seed(args.seed))
    except HandeyeError:
        bus.shutdown()
        plant.close()
        raise
    units.start()
    print(f"serving {len(units.nodes)} servo-valve node(s) {sorted(units.nodes)} on "
          f"{args.interface}/{args.channel} ({'lock-step' if args.lockstep else 'real time'})",
          flush=True)
    try:
        while not stop.wait(0.2):
            pass
    finally:
        summary = units.summary()
        units.close()
        bus.shutdown()
        plant.close()
        print(f"stopped: {summary}", flush=True)
    return 0


