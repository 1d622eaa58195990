"""Rigs served over the network: a remote run is the in-process run bit for bit; one
master; faults on both sides end cleanly; the wire refuses what it does not know."""

from __future__ import annotations

import json
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager

import msgpack
import numpy as np
import psutil
import pytest

zmq = pytest.importorskip("zmq", reason="the `remote` extra (pyzmq) is not installed")

from handeye_hal.errors import ConfigError  # noqa: E402
from handeye_hal.recording import load_log  # noqa: E402
from handeye_hal.registry import default_registry  # noqa: E402
from handeye_hal.remote.client import RemotePlant, RemoteRigError, RigBusyError  # noqa: E402
from handeye_hal.remote.server import RigServer  # noqa: E402
from handeye_hal.remote.wire import (  # noqa: E402
    VERSION,
    WireError,
    check_request,
    decode,
    encode,
)
from handeye_hal.runner import run_scenario  # noqa: E402
from handeye_hal.scenario import load_scenario  # noqa: E402

from ..conftest import SCENARIOS, wait_until  # noqa: E402


@contextmanager
def served(plant_name: str, **params) -> Iterator[RigServer]:
    """A rig server for a fresh plant, on a free loopback port, in a thread."""
    plant = default_registry.load("plants", plant_name)(**params)
    server = RigServer(plant, plant_name, "tcp://127.0.0.1:0", master_timeout=0.5)
    stop = threading.Event()
    thread = threading.Thread(target=server.serve, args=(stop,), daemon=True)
    thread.start()
    try:
        yield server
    finally:
        stop.set()
        thread.join(timeout=10)
        server.close()


def same_run(local, remote) -> None:
    a, b = load_log(local.directory), load_log(remote.directory)
    assert list(a) == list(b) and a.rows == b.rows > 0
    for name in a:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)
    assert local.metrics == remote.metrics


def test_a_served_softarm_gives_the_pid_run_bit_for_bit(tmp_path):
    """Through `handeye rig serve` in its own process, as a lab runs it."""
    server = subprocess.Popen(
        [sys.executable, "-m", "handeye_hal.cli", "rig", "serve",
         str(SCENARIOS / "softarm-sine-pid.toml"), "--endpoint", "tcp://127.0.0.1:0",
         "--once"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = server.stdout.readline()
        assert line.startswith("serving plant softarm on tcp://127.0.0.1:"), line
        endpoint = line.split()[-1]
        short = ["duration=4.0"]
        local = run_scenario(load_scenario(SCENARIOS / "softarm-sine-pid.toml", short),
                             tmp_path / "local", progress=False)
        remote = run_scenario(load_scenario(
            SCENARIOS / "softarm-sine-pid.toml",
            [*short, f'plant = {{ name = "remote", endpoint = "{endpoint}" }}']),
            tmp_path / "remote", progress=False)
        assert server.wait(timeout=20) == 0  # --once: it stops after the goodbye
    finally:
        if server.poll() is None:
            server.kill()
            server.wait()
        server.stdout.close()
        server.stderr.close()
    same_run(local, remote)
    manifest = json.loads((remote.directory / "manifest.json").read_text())
    assert manifest["plant"]["served"] == "softarm"
    # one round trip a tick: the SoftArm's truth waits for its step, so it comes with the
    # readings (and the commands with the next step)
    assert remote.ticks <= manifest["plant"]["requests"] <= remote.ticks + 5
    assert manifest["plant"]["late"] == 0


def test_oscar_positioning_through_a_served_rig_is_the_in_process_run(tmp_path):
    """Scene capabilities (place the object and the robot, render the goal view) and
    camera frames go over the wire too."""
    short = ["duration=6.0", "task.goals=10", "task.last=5", "recording.plots=false"]
    local = run_scenario(load_scenario(SCENARIOS / "oscar-positioning.toml", short),
                         tmp_path / "local", progress=False)
    with served("oscar") as server:
        remote = run_scenario(load_scenario(
            SCENARIOS / "oscar-positioning.toml",
            [*short, f'plant = {{ name = "remote", endpoint = "{server.endpoint}" }}']),
            tmp_path / "remote", progress=False)
    same_run(local, remote)
    requests = json.loads((remote.directory / "manifest.json").read_text())["plant"]
    assert requests["requests"] >= 2 * remote.ticks  # its truth changes with a command


def test_one_master_at_a_time_and_the_next_after_a_goodbye():
    with served("fake-arm") as server:
        first = RemotePlant(endpoint=server.endpoint)
        try:
            with pytest.raises(RigBusyError, match=r"already has a controller.*one master"):
                RemotePlant(endpoint=server.endpoint)
        finally:
            first.close()
        second = RemotePlant(endpoint=server.endpoint)  # the first said goodbye
        second.close()
        assert server.counts["refused"] == 1 and server.counts["masters"] == 2


def test_a_lost_controller_leaves_the_plant_vented_and_a_new_one_may_connect():
    with served("softarm", joints=1) as server:
        plant = RemotePlant(endpoint=server.endpoint)
        valves = plant.devices.valves
        plant.reset(0)
        valves.activate()
        valves.set_pressures([5e5, 5e5])
        for _ in range(50):
            plant.step(0.02)
        raised = valves.read_pressures().p.copy()
        assert np.all(raised > 4e5)
        plant._link.close()  # the controller dies: no goodbye
        plant._closed = True
        for device in plant.devices.present().values():
            device.close()
        assert wait_until(lambda: server.counts["lost"] == 1, timeout=5)
        time.sleep(1.0)  # the server's own clock vents the plant
        again = RemotePlant(endpoint=server.endpoint)
        try:
            with again.devices.valves as valves:
                vented = valves.read_pressures().p
            assert np.all(vented < 0.5 * raised), (raised, vented)
        finally:
            again.close()


def test_a_busy_controller_is_kept_alive_and_a_strangers_keepalive_is_refused():
    """A controller that sends nothing for three master timeouts (training, a plot) is
    not taken for lost while its process lives: its link's keep-alive is heard."""
    with served("fake-arm") as server:  # master_timeout 0.5 s
        plant = RemotePlant(endpoint=server.endpoint)
        try:
            plant.reset(0)
            time.sleep(1.5)
            plant.step(0.01)  # still the master
            assert server.counts["lost"] == 0
            context = zmq.Context()
            stranger = context.socket(zmq.DEALER)
            stranger.setsockopt(zmq.ROUTING_ID, b"someone.alive")
            stranger.connect(server.endpoint)
            try:
                stranger.send(encode({"id": 1, "ops": [{"op": "alive"}]}))
                assert stranger.poll(5000)
                assert "not the rig's master" in decode(stranger.recv())["error"]["message"]
            finally:
                stranger.close()
                context.term()
        finally:
            plant.close()


def test_a_hung_controller_is_lost_after_the_busy_limit(monkeypatch):
    """The keep-alive speaks for a busy controller only so long: one silent past the
    link's busy limit is taken for lost, the plant goes to its safe state."""
    from handeye_hal.remote import link

    monkeypatch.setattr(link, "BUSY_LIMIT", 0.3)
    with served("fake-arm") as server:  # master_timeout 0.5 s
        plant = RemotePlant(endpoint=server.endpoint)
        try:
            plant.reset(0)
            assert wait_until(lambda: server.counts["lost"] == 1, timeout=5)
        finally:
            plant._link.close()
            plant._closed = True
            for device in plant.devices.present().values():
                device.close()


def test_a_server_that_dies_fails_the_run_within_the_timeout_with_its_log_whole(tmp_path):
    server = subprocess.Popen(
        [sys.executable, "-m", "handeye_hal.cli", "rig", "serve",
         str(SCENARIOS / "softarm-sine-pid.toml"), "--endpoint", "tcp://127.0.0.1:0"],
        stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    try:
        endpoint = server.stdout.readline().split()[-1]
        threading.Timer(2.0, server.kill).start()
        scenario = load_scenario(SCENARIOS / "softarm-sine-pid.toml", [
            "duration=600.0", f'plant = {{ name = "remote", endpoint = "{endpoint}", '
                              'timeout = 0.5 }'])
        started = time.monotonic()
        with pytest.raises(RemoteRigError, match=r"did not answer .* within 0\.5 s"):
            run_scenario(scenario, tmp_path / "run", progress=False)
        assert time.monotonic() - started < 10.0
    finally:
        server.kill()
        server.wait()
        server.stdout.close()
    manifest = json.loads((tmp_path / "run" / "manifest.json").read_text())
    assert manifest["status"] == "failed" and "did not answer" in manifest["error"]
    assert 0 < load_log(tmp_path / "run").rows == manifest["ticks"]
    assert "did not answer" in (tmp_path / "run" / "run.log").read_text()


def test_a_rig_that_answers_garbage_or_another_version_is_one_line():
    context = zmq.Context()
    fake = context.socket(zmq.ROUTER)
    port = fake.bind_to_random_port("tcp://127.0.0.1")
    replies = [b"\x93not msgpack at all", encode({"id": 1, "results": [None]})
               .replace(b"\xa1v\x02", b"\xa1v\x07")]

    def answer(reply: bytes) -> None:
        identity, _ = fake.recv_multipart()
        fake.send_multipart([identity, reply])

    for reply, expected in zip(replies, ("cannot read: not a msgpack message",
                                         "protocol version 7, but this side speaks version 2"),
                               strict=True):
        thread = threading.Thread(target=answer, args=(reply,), daemon=True)
        thread.start()
        with pytest.raises(RemoteRigError, match=expected):
            RemotePlant(endpoint=f"tcp://127.0.0.1:{port}", timeout=2.0)
        thread.join(timeout=5)
    fake.close()
    context.term()


def test_the_server_refuses_garbage_and_other_versions_and_goes_on():
    with served("fake-arm") as server:
        context = zmq.Context()
        client = context.socket(zmq.DEALER)
        client.connect(server.endpoint)
        try:
            for payload, message in (
                    (b"\xc1", "not a msgpack message"),
                    (msgpack.packb([1, 2]), "a message must be a map"),
                    (encode({"id": 3, "ops": [{"op": "hello"}]}), "missing client, mode"),
                    (encode({"id": 4, "ops": [{"op": "launch"}]}), "unknown op 'launch'"),
                    (encode({"id": 5, "ops": [{"op": "step", "dt": "0.02"}]}),
                     "dt must be int or float, got str")):
                client.send(payload)
                assert client.poll(5000)
                reply = decode(client.recv())
                assert message in reply["error"]["message"], reply
            client.send(encode({"id": 6, "ops": [{"op": "sense", "truth": False}]}))  # no hello
            assert client.poll(5000)
            assert "begin with hello" in decode(client.recv())["error"]["message"]
            client.send(msgpack.packb({"v": 3, "id": 7, "ops": [{"op": "time"}]}))
            assert client.poll(5000)
            raw = msgpack.unpackb(client.recv())
            assert raw["v"] == VERSION and "protocol version 3, but this side speaks " \
                "version 2" in raw["error"]["message"]
        finally:
            client.close()
            context.term()
        plant = RemotePlant(endpoint=server.endpoint)  # still serving
        plant.close()
        assert server.counts["garbage"] == 6


def test_wire_arrays_arrive_bit_for_bit_and_foreign_types_are_refused():
    values = np.array([0.1, np.pi, -0.0, np.nan, np.inf, 5e-324])
    image = np.arange(12, dtype=np.uint8).reshape(3, 4)
    message = decode(encode({"id": 1, "ops": [{"op": "pressures", "values": values}],
                             "image": image}))
    np.testing.assert_array_equal(message["ops"][0]["values"], values)
    assert message["ops"][0]["values"].tobytes() == values.tobytes()
    assert message["image"].dtype == np.uint8 and message["image"].shape == (3, 4)
    with pytest.raises(WireError, match="cannot send an array of dtype"):
        encode({"x": np.array(["a"])})
    with pytest.raises(WireError, match="cannot send a object"):
        encode({"x": object()})
    with pytest.raises(WireError, match="unexpected seed"):
        check_request({"id": 1, "ops": [{"op": "step", "dt": 0.02, "seed": 1}]})


def test_the_remote_plant_refuses_bad_settings_and_a_missing_rig():
    with pytest.raises(ConfigError, match="expected 'lockstep' or 'realtime'"):
        RemotePlant(mode="fast")
    started = time.monotonic()
    with pytest.raises(RemoteRigError, match=r"did not answer hello within 0\.3 s.*rig serve"):
        RemotePlant(endpoint="tcp://127.0.0.1:9", timeout=0.3)
    assert time.monotonic() - started < 3.0


def test_real_time_mode_counts_late_replies_and_runs_on_the_servers_clock(tmp_path):
    with served("softarm", joints=1) as server:
        scenario = load_scenario(SCENARIOS / "softarm-sine-pid.toml", [
            "duration=1.0", "recording.plots=false",
            f'plant = {{ name = "remote", endpoint = "{server.endpoint}", '
            'mode = "realtime", deadline = 1e-6 }'])
        result = run_scenario(scenario, tmp_path / "run", realtime=True, progress=False)
    assert result.status == "completed"
    manifest = json.loads((tmp_path / "run" / "manifest.json").read_text())
    assert manifest["plant"]["mode"] == "realtime"
    assert manifest["plant"]["late"] > 0  # a microsecond is never enough
    # the late answers' round trips count too (they are longer than the deadline), and
    # every tick's sensing and command was answered
    assert manifest["plant"]["requests"] >= 2 * manifest["plant"]["late"]
    assert manifest["plant"]["round_trip_ms"]["median"] > 1e-3
    log = load_log(tmp_path / "run")
    assert np.ptp(log["q"]) > 0  # the joint moved on the server's clock


def test_a_served_rig_binds_loopback_unless_told(tmp_path):
    config = tmp_path / "plant.toml"
    config.write_text('[plant]\nname = "fake-arm"\n')
    server = subprocess.Popen([sys.executable, "-m", "handeye_hal.cli", "rig", "serve",
                               str(config)], stdout=subprocess.PIPE,
                              stderr=subprocess.DEVNULL, text=True)
    try:
        assert server.stdout.readline().strip() == \
            "serving plant fake-arm on tcp://127.0.0.1:5555"
        listening = [c.laddr for c in psutil.Process(server.pid).net_connections("tcp")
                     if c.status == psutil.CONN_LISTEN]
        assert listening and all(address.ip == "127.0.0.1" for address in listening)
    finally:
        server.terminate()
        server.wait(timeout=10)
        server.stdout.close()


def test_a_plant_that_says_its_truth_waits_for_its_step_is_held_to_it():
    """OSCAR draws joint 5's error with each set-point, which moves the tool at once: it
    must not claim it (and so costs a served run its second round trip a tick)."""
    from handeye_hal.testing import check_plant
    from handeye_plants.oscar import OscarPlant

    class Claiming(OscarPlant):
        truth_waits_for_step = True

    report = check_plant(Claiming)
    assert not report.ok
    assert any("a command changed tool_position" in problem for problem in report.problems)
    assert not OscarPlant.truth_waits_for_step


@pytest.mark.parametrize("name, params", [
    ("fake-arm", {"valves": True, "camera": True, "gripper": True}), ("softarm", {}),
    ("oscar", {})])
def test_a_served_plant_passes_the_plant_checker_as_the_remote_plant(name, params):
    """Devices, seeds, snapshots, truth, poses, adjustments and scene capabilities, all
    through the wire."""
    from handeye_hal.testing import check_plant

    with served(name, **params) as server:
        check_plant(lambda: RemotePlant(endpoint=server.endpoint)).raise_for_problems()


def test_events_reach_a_served_plant_and_a_wrong_one_is_refused_at_build(tmp_path):
    """The remote plant's class cannot say what its plant adjusts: events are checked when
    the rig is built, against the served plant."""
    with served("softarm", joints=1) as server:
        plant = f'plant = {{ name = "remote", endpoint = "{server.endpoint}" }}'
        event = ['events = [{ at = 1.0, set = { payload_g = 300 } }]']
        result = run_scenario(load_scenario(SCENARIOS / "softarm-sine-pid.toml", [
            "duration=2.0", "recording.plots=false", plant, *event]), tmp_path / "ok",
            progress=False)
        assert result.status == "completed"
        assert load_log(result.directory)["events"][-1] == 1.0
        with pytest.raises(ConfigError, match=r"events\[0\]\.set\.colour.*cannot adjust"):
            run_scenario(load_scenario(SCENARIOS / "softarm-sine-pid.toml", [
                "duration=2.0", plant, 'events = [{ at = 1.0, set = { colour = 3 } }]']),
                tmp_path / "bad", progress=False)


def test_real_time_with_a_camera_keeps_the_frames_of_late_replies(tmp_path):
    """A late answer carries a new frame's image once: it must be kept, or the next
    answer (without the image) cannot be read."""
    with served("oscar") as server:
        scenario = load_scenario(SCENARIOS / "oscar-positioning.toml", [
            "duration=2.0", "task.goals=2", "recording.plots=false",
            f'plant = {{ name = "remote", endpoint = "{server.endpoint}", '
            'mode = "realtime", deadline = 1e-6 }'])
        result = run_scenario(scenario, tmp_path / "run", realtime=True, progress=False)
    assert result.status == "completed"
    manifest = json.loads((tmp_path / "run" / "manifest.json").read_text())
    assert manifest["plant"]["late"] > 0
    assert np.ptp(load_log(tmp_path / "run")["frame.sequence"]) > 10  # frames kept coming
