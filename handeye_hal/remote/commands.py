"""``handeye rig serve FILE``: serve the plant of a TOML file's ``[plant]`` table.

The file may be a whole scenario (only its ``[plant]`` table is read) or a file of that
table alone; ``--set KEY=VALUE`` overrides it (``--set plant.joints=3``). The server binds
``tcp://127.0.0.1:5555`` unless ``--endpoint`` names another address, prints the endpoint
it bound on one line, and serves until interrupted (or, with ``--once``, until its first
controller says goodbye or is lost). ``--live HOST:PORT`` streams the served plant as it
runs (:mod:`handeye_hal.remote.view`) and writes it to ``--record`` (an MCAP file).
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading
from pathlib import Path
from typing import Any

from handeye_hal.errors import ConfigError

__all__ = ["register"]


def _serve(args: argparse.Namespace) -> int:
    from handeye_hal.registry import default_registry
    from handeye_hal.remote.server import RigServer
    from handeye_hal.rig import construct
    from handeye_hal.scenario import apply_overrides, parse_toml, plugin_table

    path = Path(args.file)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"cannot read {str(path)!r}: {exc.strerror}") from exc
    raw = apply_overrides(parse_toml(text, str(path)), args.set)
    if "plant" not in raw:
        raise ConfigError(f"{path} has no [plant] table: give a scenario, or a file with "
                          "[plant] and its name")
    if args.record is not None and not args.live:
        raise ConfigError("--record writes what --live streams: give --live HOST:PORT too")
    if not args.live_period > 0:
        raise ConfigError(f"--live-period must be > 0 s, got {args.live_period}")
    config = plugin_table(raw["plant"], "plant", "plants", default_registry)
    plant = construct(config, "plant", default_registry)
    view = _view(plant, args, {"plant": raw["plant"]}) if args.live else None
    try:
        server = RigServer(plant, config.name, args.endpoint,
                           master_timeout=args.master_timeout, step_period=args.step_period,
                           on_step=view.on_step if view else None)
    except BaseException:
        plant.close()
        if view is not None:
            view.close({})
        raise
    stop = threading.Event()

    def on_signal(signum: int, frame: Any) -> None:
        stop.set()

    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    if args.once:
        server.on_master_gone = stop.set

    def ready(endpoint: str) -> None:
        print(f"serving plant {config.name} on {endpoint}", flush=True)
        if view is not None:
            print(f"live view on {view.live_url} (recording {args.record})", flush=True)

    try:
        server.serve(stop, ready=ready)
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
        try:
            server.close()  # the clock stops first: nothing steps the view after
        finally:
            if view is not None:
                view.close(dict(server.counts))
    print(f"stopped: {server.counts['requests']} requests answered, "
          f"{server.counts['refused']} refused, {server.counts['garbage']} unreadable, "
          f"{server.counts['lost']} controllers lost", file=sys.stderr)
    return 0


def _view(plant: Any, args: argparse.Namespace, config: dict[str, Any]) -> Any:
    """The live view of ``--live`` (and its recording, ``--record``)."""
    import tomli_w

    from handeye_hal.remote.view import ServedView
    from handeye_hal.scenario import split_address

    try:
        split_address(args.live, "--live")
    except BaseException:
        plant.close()
        raise
    if args.record is None:
        args.record = Path("rig-serve.mcap")
    try:
        return ServedView(plant, args.record, args.live, tomli_w.dumps(config),
                          period=args.live_period)
    except BaseException:
        plant.close()
        raise


def register(sub: Any) -> None:
    """Add ``rig serve`` to the ``handeye`` command line."""
    rig = sub.add_parser("rig", help="serve a plant to controllers on other computers",
                         description="Rigs served over the network (docs/rigs.md).")
    commands = rig.add_subparsers(dest="rig_command", metavar="COMMAND", required=True)
    serve = commands.add_parser(
        "serve", help="serve the plant of a TOML file's [plant] table",
        description="Serve a plant to one controller at a time over ZeroMQ (lock-step or "
                    "real time, as the controller asks); a scenario uses it with "
                    "[plant] name = \"remote\", endpoint = \"tcp://HOST:PORT\".")
    serve.add_argument("file", type=Path, help="a scenario or a file with a [plant] table")
    serve.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                       help="override a value, e.g. --set plant.joints=3 (TOML; repeatable)")
    serve.add_argument("--endpoint", default="tcp://127.0.0.1:5555",
                       help="ZeroMQ endpoint to bind (default tcp://127.0.0.1:5555, loopback "
                            "only; port 0 picks a free port)")
    serve.add_argument("--master-timeout", type=float, default=2.0, metavar="SECONDS",
                       help="a controller silent this long is lost: the plant goes to its "
                            "safe state and the next controller may connect (default 2)")
    serve.add_argument("--step-period", type=float, default=0.005, metavar="SECONDS",
                       help="the server's own clock in real-time mode and in the safe "
                            "state (default 0.005)")
    serve.add_argument("--live", metavar="HOST:PORT", default="",
                       help="stream the plant's truth, camera frames, poses and arm over the "
                            "Foxglove WebSocket protocol (e.g. 127.0.0.1:8765; extra live)")
    serve.add_argument("--record", type=Path, default=None, metavar="FILE",
                       help="with --live: the MCAP file written beside the stream (default "
                            "rig-serve.mcap)")
    serve.add_argument("--live-period", type=float, default=0.04, metavar="SECONDS",
                       help="with --live: least plant time between two streamed steps "
                            "(default 0.04)")
    serve.add_argument("--once", action="store_true",
                       help="stop when the first controller says goodbye or is lost")
    serve.set_defaults(func=_serve)
