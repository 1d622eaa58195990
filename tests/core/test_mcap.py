"""run.mcap: the same samples as log.csv, decodable images and poses, killed runs readable,
and ``handeye export-mcap`` of a run directory."""

import base64
import io
import json
import os
import signal as signals
import subprocess
import sys
import time

import can
import numpy as np
import pytest
from mcap.exceptions import EndOfFile
from mcap.reader import make_reader
from mcap.records import Message
from mcap.stream_reader import StreamReader
from PIL import Image

from handeye_hal.errors import ConfigError
from handeye_hal.mcap_export import export_mcap
from handeye_hal.recording import load_log
from handeye_hal.runner import run_scenario
from handeye_hal.scenario import load_scenario

from ..conftest import REPO, SCENARIOS


def messages(path, topic):
    with open(path, "rb") as f:
        return [json.loads(m.data) for _, _, m in make_reader(f).iter_messages(topics=[topic])]


def assert_same_samples(path, log):
    rows = messages(path, "/signals")
    assert len(rows) == log.rows
    for signal in log.signals:
        recorded = np.array([np.nan if r[signal.name] is None else r[signal.name] for r in rows],
                            dtype=float)
        np.testing.assert_array_equal(recorded.reshape(log[signal.name].shape),
                                      log[signal.name])


def test_the_mcap_file_holds_the_logs_samples_and_its_metadata(tmp_path):
    scenario = load_scenario(SCENARIOS / "quickstart.toml", ["recording.mcap=true"])
    result = run_scenario(scenario, tmp_path / "run", progress=False)
    path = tmp_path / "run" / "run.mcap"
    assert_same_samples(path, load_log(tmp_path / "run"))
    with open(path, "rb") as f:
        metadata = {m.name: m.metadata for m in make_reader(f).iter_metadata()}
    assert "scenario.toml" in metadata["config"]
    assert json.loads(metadata["metrics"]["rms_error_deg"]) == result.metrics["rms_error_deg"]


def test_frames_and_poses_are_recorded(tmp_path):
    scenario = load_scenario(SCENARIOS / "oscar-positioning.toml",
                             ["task.goals=2", "recording.mcap=true", "recording.plots=false"])
    run_scenario(scenario, tmp_path / "run", progress=False)
    path = tmp_path / "run" / "run.mcap"
    images = messages(path, "/camera")
    assert images
    image = Image.open(io.BytesIO(base64.b64decode(images[0]["data"])))
    assert image.size == (512, 480) and images[0]["format"] == "jpeg"
    transform = messages(path, "/tf")[0]["transforms"][0]
    assert transform["child_frame_id"] == "tool"
    q = transform["rotation"]
    assert abs(q["x"] ** 2 + q["y"] ** 2 + q["z"] ** 2 + q["w"] ** 2 - 1) < 1e-9


@pytest.mark.slow
def test_a_killed_run_leaves_a_readable_mcap_file(tmp_path):
    out = tmp_path / "run"
    process = subprocess.Popen(
        [sys.executable, "-m", "handeye_hal.cli", "run", str(SCENARIOS / "oscar-positioning.toml"),
         "--out", str(out), "--mcap", "--no-progress"], cwd=REPO,
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    path = out / "run.mcap"
    deadline = time.monotonic() + 60
    while (not path.exists() or path.stat().st_size < 600_000) and time.monotonic() < deadline:
        time.sleep(0.2)
    os.kill(process.pid, signals.SIGKILL)
    process.wait()
    read = []
    with open(path, "rb") as f:
        try:
            for record in StreamReader(f).records:
                if isinstance(record, Message):
                    read.append(json.loads(record.data))
        except EndOfFile:  # the chunk being written when the run died
            pass
    assert len(read) > 50
    assert any("t" in message for message in read)
    deadline = time.monotonic() + 20  # the writer process finishes the file on its own
    summary = None
    while summary is None and time.monotonic() < deadline:
        time.sleep(0.5)
        with open(path, "rb") as f:
            try:
                summary = make_reader(f).get_summary()
            except Exception:  # not finished yet
                summary = None
    assert summary is not None and summary.statistics.message_count >= len(read)


def test_export_mcap_of_a_run_directory_with_a_can_trace(tmp_path):
    run_scenario(load_scenario(SCENARIOS / "quickstart.toml"), tmp_path / "run",
                 progress=False)
    with can.Logger(str(tmp_path / "run" / "can.log")) as trace:
        for k in range(3):
            trace.on_message_received(can.Message(timestamp=100.0 + k, arbitration_id=0x181,
                                                  data=bytes([k, 1, 2]), is_extended_id=False))
    path = export_mcap(tmp_path / "run")
    assert_same_samples(path, load_log(tmp_path / "run"))
    frames = messages(path, "/can")
    assert [f["data"] for f in frames] == ["000102", "010102", "020102"]
    assert frames[0]["id"] == 0x181
    with pytest.raises(ConfigError, match="exists"):
        export_mcap(tmp_path / "run")
    with pytest.raises(ConfigError, match="not a run directory"):
        export_mcap(tmp_path)


def channel_topics(path):
    with open(path, "rb") as f:
        return {channel.topic for channel in make_reader(f).get_summary().channels.values()}


def test_can_frames_are_on_simulated_time_and_no_channel_is_empty(tmp_path):
    """A lock-step trace: the k-th SYNC at k periods of simulated time, the TPDOs that
    answer it just after; the quickstart has no camera, poses or bus, so no such channel."""
    run_scenario(load_scenario(SCENARIOS / "quickstart.toml"), tmp_path / "run",
                 progress=False)
    assert channel_topics(export_mcap(tmp_path / "run", tmp_path / "plain.mcap")) == \
        {"/signals"}
    with can.Logger(str(tmp_path / "run" / "can.log")) as trace:
        for k in range(1, 4):  # wall clock: 1000 s on, 3 ms per tick
            wall = 1000.0 + 0.003 * k
            trace.on_message_received(can.Message(timestamp=wall, arbitration_id=0x080,
                                                  data=b"", is_extended_id=False))
            trace.on_message_received(can.Message(timestamp=wall + 0.001,
                                                  arbitration_id=0x181, data=b"\x01" * 6,
                                                  is_extended_id=False))
    path = export_mcap(tmp_path / "run")
    with open(path, "rb") as f:
        stamps = [m.log_time / 1e9 for _, _, m in make_reader(f).iter_messages(topics=["/can"])]
    period = load_scenario(tmp_path / "run" / "config.toml").period
    np.testing.assert_allclose(stamps[0::2], [period, 2 * period, 3 * period])  # SYNCs
    assert all(stamps[i] < stamps[i + 1] for i in range(len(stamps) - 1))
    assert "/camera" not in channel_topics(path)


def test_a_garbled_run_directory_exports_or_says_why_and_leaves_no_partial_file(tmp_path):
    run_scenario(load_scenario(SCENARIOS / "quickstart.toml"), tmp_path / "run",
                 progress=False)
    (tmp_path / "run" / "metrics.json").write_text("{not json")
    (tmp_path / "run" / "manifest.json").write_text("42")
    path = export_mcap(tmp_path / "run", tmp_path / "a.mcap")  # left out, with a warning
    assert_same_samples(path, load_log(tmp_path / "run"))
    (tmp_path / "run" / "can.log").write_bytes(b"\x00\xff garbage \x89PNG\n" * 50)
    with pytest.raises(ConfigError, match="no CAN trace python-can reads"):
        export_mcap(tmp_path / "run", tmp_path / "b.mcap")
    assert not (tmp_path / "b.mcap").exists()
