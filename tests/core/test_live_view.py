"""The live view: a WebSocket client (the `websockets` library, speaking the Foxglove
WebSocket protocol as the Foxglove app does) connects to a running run, subscribes to
every channel and decodes messages of each topic; run.mcap carries the same topics and
schemas."""

from __future__ import annotations

import base64
import json
import struct
import threading
import time

import pytest

pytest.importorskip("foxglove", reason="the `live` extra (foxglove-sdk) is not installed")
pytest.importorskip("mcap", reason="the `recording` extra (mcap) is not installed")
websockets_sync = pytest.importorskip("websockets.sync.client",
                                      reason="the test extra's websockets is not installed")

from handeye_hal.errors import ConfigError  # noqa: E402
from handeye_hal.runner import run_scenario  # noqa: E402
from handeye_hal.scenario import load_scenario  # noqa: E402

from ..conftest import SCENARIOS, wait_until  # noqa: E402

SHORT = ["duration=4.0", "task.goals=10", "task.last=5", "recording.plots=false"]


def watch(url: str, topics: set[str], timeout: float = 20.0) -> tuple[dict, dict]:
    """Subscribe to every channel advertised; the first decoded message of each of
    ``topics``, and each channel's advertisement, by topic."""
    advertised: dict[int, dict] = {}
    first: dict[str, dict] = {}
    subscription_topic: dict[int, str] = {}
    with websockets_sync.connect(url, subprotocols=["foxglove.sdk.v1",
                                                    "foxglove.websocket.v1"]) as socket:
        end = time.monotonic() + timeout
        while set(first) < topics and time.monotonic() < end:
            try:
                message = socket.recv(timeout=1.0)
            except TimeoutError:
                continue
            if isinstance(message, str):
                data = json.loads(message)
                if data.get("op") == "advertise":
                    for channel in data["channels"]:
                        advertised[channel["id"]] = channel
                        k = len(subscription_topic) + 1
                        subscription_topic[k] = channel["topic"]
                        socket.send(json.dumps({"op": "subscribe", "subscriptions": [
                            {"id": k, "channelId": channel["id"]}]}))
            elif message[0] == 0x01:  # message data: subscription, log time, payload
                subscription, _ = struct.unpack_from("<IQ", message, 1)
                topic = subscription_topic[subscription]
                first.setdefault(topic, json.loads(bytes(message[13:])))
    return first, {c["topic"]: c for c in advertised.values()}


def test_a_websocket_client_decodes_every_topic_of_a_live_run(tmp_path):
    scenario = load_scenario(SCENARIOS / "oscar-positioning.toml",
                             [*SHORT, 'recording.live = "127.0.0.1:0"'])
    assert scenario.recording.mcap  # the live view writes run.mcap too
    result: dict = {}
    runner = threading.Thread(target=lambda: result.update(run=run_scenario(
        scenario, tmp_path / "run", realtime=True, progress=False)), daemon=True)
    runner.start()
    manifest = tmp_path / "run" / "manifest.json"
    assert wait_until(lambda: manifest.exists() and "live" in manifest.read_text(), 20)
    url = json.loads(manifest.read_text())["live"]
    assert url.startswith("ws://127.0.0.1:")
    first, channels = watch(url, {"/signals", "/camera", "/tf"})
    runner.join(timeout=60)
    assert result["run"].status == "completed"
    assert set(first) >= {"/signals", "/camera", "/tf"}, first.keys()
    assert "q" in first["/signals"] and len(first["/signals"]["q"]) == 3
    image = base64.b64decode(first["/camera"]["data"])
    assert first["/camera"]["format"] == "jpeg" and image[:2] == b"\xff\xd8"
    assert {t["child_frame_id"] for t in first["/tf"]["transforms"]} >= {"tool", "camera"}
    # the recorded file: the same topics, with the same schemas
    from mcap.reader import make_reader

    with (tmp_path / "run" / "run.mcap").open("rb") as stream:
        summary = make_reader(stream).get_summary()
    recorded = {c.topic: summary.schemas[c.schema_id] for c in summary.channels.values()}
    for topic in ("/signals", "/camera", "/tf"):
        assert channels[topic]["schemaName"] == recorded[topic].name
        assert json.loads(channels[topic]["schema"]) == json.loads(recorded[topic].data)


def test_a_bad_live_address_is_refused_before_the_run():
    with pytest.raises(ConfigError, match=r"recording\.live: expected HOST:PORT"):
        load_scenario(SCENARIOS / "oscar-positioning.toml", ['recording.live = "8765"'])


def test_a_served_rig_streams_its_plant_live_while_a_controller_drives_it(tmp_path):
    """`handeye rig serve --live` (bemmel's view at the robot): a WebSocket client sees the
    served OSCAR's truth, camera, poses and arm while a remote run drives it; the recorded
    file carries the same."""
    import subprocess
    import sys

    record = tmp_path / "served.mcap"
    server = subprocess.Popen(
        [sys.executable, "-m", "handeye_hal.cli", "rig", "serve",
         str(SCENARIOS / "oscar-positioning.toml"), "--endpoint", "tcp://127.0.0.1:0",
         "--live", "127.0.0.1:0", "--record", str(record), "--once"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        endpoint = server.stdout.readline().split()[-1]
        line = server.stdout.readline()
        assert line.startswith("live view on ws://127.0.0.1:"), line
        url = line.split()[3]
        import psutil

        pids = {server.pid, *(c.pid for c in psutil.Process(server.pid).children(True))}
        bound = [c.laddr.ip for c in psutil.net_connections(kind="inet")
                 if c.status == psutil.CONN_LISTEN and c.pid in pids]
        assert len(bound) >= 2 and set(bound) == {"127.0.0.1"}, bound  # rig and live view
        scenario = load_scenario(SCENARIOS / "oscar-positioning.toml", [
            *SHORT, "duration=8.0", f'plant = {{ name = "remote", endpoint = "{endpoint}" }}'])
        result: dict = {}
        runner = threading.Thread(target=lambda: result.update(run=run_scenario(
            scenario, tmp_path / "run", realtime=True, progress=False)), daemon=True)
        runner.start()
        first, _ = watch(url, {"/signals", "/camera", "/tf", "/arm"})
        runner.join(timeout=60)
        assert server.wait(timeout=30) == 0
    finally:
        if server.poll() is None:
            server.kill()
            server.wait()
        server.stdout.close()
        server.stderr.close()
    assert result["run"].status == "completed"
    assert set(first) >= {"/signals", "/camera", "/tf", "/arm"}, first.keys()
    assert len(first["/signals"]["truth.tool_position"]) == 3
    frames = {t["child_frame_id"] for t in first["/tf"]["transforms"]}
    assert {"tool", "camera", "link/link1", "link/link6"} <= frames
    assert len(first["/arm"]["entities"][0]["lines"][0]["points"]) == 7  # base, six links
    from mcap.reader import make_reader

    with record.open("rb") as stream:
        reader = make_reader(stream)
        topics = {c.topic for c in reader.get_summary().channels.values()}
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
        stream.seek(0)
        last: dict = {}
        for _, channel, message in make_reader(stream).iter_messages(topics=["/tf", "/arm"]):
            last[channel.topic] = (message.log_time, json.loads(message.data))
    assert topics >= {"/signals", "/camera", "/tf", "/arm"}
    assert int(metadata["served"]["masters"]) == 1
    assert last["/tf"][0] == last["/arm"][0]  # written together, each step
    tool = next(t for t in last["/tf"][1]["transforms"] if t["child_frame_id"] == "tool")
    points = last["/arm"][1]["entities"][0]["lines"][0]["points"]
    assert points[-1] == tool["translation"]  # the arm ends at the tool


def test_a_recorded_arm_run_draws_the_arm_of_its_description(tmp_path):
    """run.mcap of an arm plant's run: /arm follows the URDF's links."""
    pytest.importorskip("yourdfpy", reason="the URDF reader needs the extra `urdf`")
    from handeye_plants.arm.urdf import resolve_package

    if not resolve_package("package://example-robot-data/robots").is_dir():
        pytest.skip("example-robot-data is not installed (test extra of handeye-plants)")
    scenario = load_scenario(SCENARIOS / "ur5-positioning.toml",
                             [*SHORT, "recording.mcap=true"])
    result = run_scenario(scenario, tmp_path / "run", progress=False)
    assert result.status == "completed"
    from mcap.reader import make_reader

    with (tmp_path / "run" / "run.mcap").open("rb") as stream:
        arm = [json.loads(m.data) for _, c, m in make_reader(stream).iter_messages(
            topics=["/arm"])]
    assert len(arm) == result.ticks
    points = arm[-1]["entities"][0]["lines"][0]["points"]
    assert len(points) == 1 + 8  # the base and the path base_link ... tool0
