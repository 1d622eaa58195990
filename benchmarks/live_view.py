"""The live view's cost: OSCAR positioning with run.mcap, with and without the live view.

Three runs of the same scenario, measured in the same run (best of ``repeats``,
interleaved): run.mcap alone (the baseline), run.mcap with the live view and nobody
watching, and with a WebSocket client subscribed to every channel in another process (the
Foxglove app's case). The live server runs in run.mcap's writer process, so the loop's own
work is the same in all three. Target (issue 29): ≤ 10 % more wall time with the view on.

    python benchmarks/live_view.py            # 40 s simulated, three repeats
    python benchmarks/live_view.py --short    # 4 s, one repeat: correctness only (CI)
"""

from __future__ import annotations

import argparse
import json
import struct
import subprocess
import sys
import threading
import time
from pathlib import Path
from tempfile import TemporaryDirectory

from handeye_hal.runner import run_scenario
from handeye_hal.scenario import load_scenario

SCENARIO = Path(__file__).resolve().parents[1] / "scenarios" / "oscar-positioning.toml"


def subscriber(manifest: Path, stop: threading.Event, counts: dict[str, int]) -> None:
    """Connect to the run's live view once it is up; subscribe to everything; count."""
    from websockets.sync.client import connect
    from websockets.typing import Subprotocol

    end = time.monotonic() + 60
    while not stop.is_set() and not (manifest.exists() and '"live"' in manifest.read_text()):
        if time.monotonic() > end:
            return
        time.sleep(0.01)
    if stop.is_set():
        return
    url = json.loads(manifest.read_text())["live"]
    protocols = [Subprotocol("foxglove.sdk.v1"), Subprotocol("foxglove.websocket.v1")]
    with connect(url, subprotocols=protocols) as socket:
        subscriptions = 0
        while not stop.is_set():
            try:
                message = socket.recv(timeout=0.2)
            except TimeoutError:
                continue
            except Exception:  # the run ended and its server went away
                return
            if isinstance(message, str):
                data = json.loads(message)
                for channel in data.get("channels", []) if data.get("op") == "advertise" \
                        else []:
                    subscriptions += 1
                    socket.send(json.dumps({"op": "subscribe", "subscriptions": [
                        {"id": subscriptions, "channelId": channel["id"]}]}))
            elif message[0] == 0x01:
                struct.unpack_from("<IQ", message, 1)
                counts["messages"] = counts.get("messages", 0) + 1


def timed(overrides: list[str], out: Path, watched: bool) -> tuple[float, int]:
    watcher = subprocess.Popen([sys.executable, __file__, "--subscribe",
                                str(out / "manifest.json")], stdout=subprocess.PIPE,
                               text=True) if watched else None
    start = time.perf_counter()
    run_scenario(load_scenario(SCENARIO, overrides), out, progress=False)
    wall = time.perf_counter() - start
    if watcher is None:
        return wall, 0
    output, _ = watcher.communicate(timeout=60)  # it stops when the server goes away
    return wall, int(output.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--short", action="store_true")
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--subscribe", metavar="MANIFEST", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.subscribe:  # the watching client, in a process of its own
        counts = {"messages": 0}
        subscriber(Path(args.subscribe), threading.Event(), counts)
        print(counts["messages"])
        return
    duration, repeats = (4.0, 1) if args.short else (40.0, 3)
    base = [f"duration={duration}", "task.goals=40", "task.last=5", "recording.plots=false",
            "recording.mcap=true"]
    live = [*base, 'recording.live = "127.0.0.1:0"']
    walls: dict[str, list[float]] = {"mcap": [], "live": [], "watched": []}
    received = 0
    with TemporaryDirectory() as work:
        for k in range(repeats):
            walls["mcap"].append(timed(base, Path(work) / f"mcap{k}", False)[0])
            walls["live"].append(timed(live, Path(work) / f"live{k}", False)[0])
            wall, received = timed(live, Path(work) / f"watched{k}", True)
            walls["watched"].append(wall)
    best = {key: min(values) for key, values in walls.items()}
    figures = {"simulated_s": duration, **{f"{k}_s": round(v, 3) for k, v in best.items()},
               "live_ratio": round(best["live"] / best["mcap"], 3),
               "watched_ratio": round(best["watched"] / best["mcap"], 3),
               "messages_received": received}
    if received == 0:
        raise SystemExit("the subscribed client received nothing from the live view")
    if args.json:
        print(json.dumps(figures, indent=2))
        return
    print(f"OSCAR positioning, {duration:g} s simulated, run.mcap written in every run"
          + (" (short run: not a measurement)" if args.short else ""))
    print(f"  run.mcap alone {best['mcap']:.2f} s; with the live view {best['live']:.2f} s "
          f"({figures['live_ratio']:.2f}x); watched by a client {best['watched']:.2f} s "
          f"({figures['watched_ratio']:.2f}x, {received} messages received); target <= 1.10x")


if __name__ == "__main__":
    main()
