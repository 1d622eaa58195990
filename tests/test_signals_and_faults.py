"""Runs stopped by signals and by faults keep a record that says what happened.

SIGINT, a second SIGINT while the run writes its record, SIGTERM and SIGKILL at random
moments of a real `handeye run` process; a full disk and a read-only file system (a tiny
tmpfs in a private mount namespace, where `unshare -m` is allowed). Every time: a readable
manifest with the right status, as many log rows as recorded ticks, and the metrics and
learned state where the run got that far.
"""

from __future__ import annotations

import json
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from handeye_hal.recording import load_log

from .conftest import REPO, SCENARIOS

pytestmark = pytest.mark.slow
RNG = np.random.default_rng(20261216)  # the "random moments", reproducible


def start_run(out: Path, scenario: str = "softarm-sine-network.toml") -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "handeye_hal.cli", "run", str(SCENARIOS / scenario),
         "--set", "duration=300.0", "--out", str(out), "--no-progress"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=REPO)


def wait_for_rows(out: Path, rows: int = 5, timeout: float = 60.0) -> None:
    """Until the run has recorded a few ticks (it is past its start-up)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        log = out / "log.csv"
        if log.exists() and log.read_text().count("\n") > rows:
            return
        time.sleep(0.05)
    raise AssertionError("the run did not start")


def check_record(out: Path, status: str) -> dict:
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["status"] == status
    log = load_log(out)
    assert log.rows > 0
    if status != "running":
        assert manifest["ticks"] == log.rows  # not one row more, not one less
        assert (out / "metrics.json").is_file()
    return manifest


@pytest.mark.parametrize("signals", [("SIGINT",), ("SIGINT", "SIGINT"), ("SIGTERM",),
                                     ("SIGTERM", "SIGINT"), ("SIGHUP",), ("SIGQUIT",)])
@pytest.mark.parametrize("trial", [0, 1])
def test_a_signal_at_a_random_moment_leaves_a_complete_record(signals, trial, tmp_path):
    out = tmp_path / "run"
    process = start_run(out)
    wait_for_rows(out)
    time.sleep(float(RNG.uniform(0.0, 1.5)))
    for name in signals:
        process.send_signal(getattr(signal, name))
        time.sleep(float(RNG.uniform(0.0, 0.1)))
    _, err = process.communicate(timeout=60)
    status = "interrupted" if signals[0] == "SIGINT" else "terminated"
    assert process.returncode == 128 + getattr(signal, signals[0]), err  # 130, 143, 129, 131
    assert "Traceback" not in err
    manifest = check_record(out, status)
    assert manifest["stop_signal"] == signals[0]
    learned = out / "learned"
    assert (learned / "state.npz").is_file()  # the local-network's state, complete ...
    assert json.loads((learned / "origin.json").read_text())["run_status"] == status
    again = subprocess.run(  # ... and it loads
        [sys.executable, "-m", "handeye_hal.cli", "run", str(SCENARIOS /
                                                             "softarm-sine-network.toml"),
         "--set", "duration=0.5", "--out", str(tmp_path / "again"), "--learned", str(learned),
         "--no-progress"], capture_output=True, text=True, cwd=REPO, check=False)
    assert again.returncode == 0, again.stderr


def test_a_killed_run_is_reported_as_killed(tmp_path):
    out = tmp_path / "run"
    process = start_run(out, "softarm-sine-pid.toml")
    wait_for_rows(out)
    time.sleep(float(RNG.uniform(0.2, 1.0)))
    process.kill()
    process.wait(timeout=30)
    check_record(out, "running")  # what the killed process left; every recorded row
    check = subprocess.run([sys.executable, "-m", "handeye_hal.cli", "check-run", str(out)],
                           capture_output=True, text=True, check=False)
    assert check.returncode == 1 and ": killed (softarm-sine-pid)" in check.stdout
    listing = subprocess.run([sys.executable, "-m", "handeye_hal.cli", "list-runs",
                              str(tmp_path)], capture_output=True, text=True, check=True)
    assert listing.stdout.startswith("killed")
    scored = subprocess.run([sys.executable, "-m", "handeye_hal.cli", "metrics", str(out)],
                            capture_output=True, text=True, check=False)
    assert scored.returncode == 0 and "rms_error_deg" in scored.stdout  # scored as it is


def _in_a_tiny_file_system(tmp_path: Path, size: str, command: str, read_only: bool = False
                           ) -> subprocess.CompletedProcess:
    """Run ``command`` (with $FS the mount point) in a private mount namespace whose
    $FS is a tmpfs of ``size``; $FS's content is copied to tmp_path/copy afterwards."""
    if shutil.which("unshare") is None:
        pytest.skip("unshare is not installed")
    probe = subprocess.run(["unshare", "-m", "true"], capture_output=True, check=False)
    if probe.returncode != 0:
        pytest.skip(f"unshare -m is not allowed here: {probe.stderr.decode().strip()}")
    fs = tmp_path / "fs"
    fs.mkdir()
    remount = f"mount -o remount,ro {fs} && " if read_only else ""
    script = (f"mount -t tmpfs -o size={size} tmpfs {fs} && {remount}"
              f"FS={fs}; {command}; status=$?; cp -r {fs} {tmp_path / 'copy'}; exit $status")
    return subprocess.run(["unshare", "-m", "--propagation", "private", "sh", "-c", script],
                          capture_output=True, text=True, cwd=REPO, check=False, timeout=300)


def test_a_full_disk_fails_the_run_with_its_reason_and_a_complete_manifest(tmp_path):
    result = _in_a_tiny_file_system(
        tmp_path, "128k", f"{sys.executable} -m handeye_hal.cli run "
        f"{SCENARIOS / 'softarm-sine-pid.toml'} --set duration=300.0 --out $FS/run "
        "--no-progress")
    assert result.returncode == 2, result.stderr
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "No space left on device" in lines[0], result.stderr
    out = tmp_path / "copy" / "run"
    manifest = json.loads((out / "manifest.json").read_text())  # complete, in place
    assert manifest["status"] == "failed" and "No space left" in manifest["error"]
    assert manifest["ticks"] == load_log(out).rows  # the log holds exactly those rows


def test_a_full_disk_after_the_first_manifest_update_keeps_the_manifest_json(tmp_path):
    """``--learned`` updates the manifest at the start (learned_from): the update is padded
    like the first, so the final in-place write still fits and stays JSON."""
    first = tmp_path / "first"
    subprocess.run([sys.executable, "-m", "handeye_hal.cli", "run",
                    str(SCENARIOS / "softarm-sine-network.toml"), "--set", "duration=1.0",
                    "--out", str(first), "--no-progress"], check=True, capture_output=True,
                   cwd=REPO)
    result = _in_a_tiny_file_system(
        tmp_path, "160k", f"{sys.executable} -m handeye_hal.cli run "
        f"{SCENARIOS / 'softarm-sine-network.toml'} --set duration=300.0 --out $FS/run "
        f"--learned {first / 'learned'} --no-progress")
    assert result.returncode == 2, result.stderr
    manifest = json.loads((tmp_path / "copy" / "run" / "manifest.json").read_text())
    assert manifest["status"] == "failed" and "No space left" in manifest["error"]


def test_a_disk_full_from_the_start_leaves_no_empty_manifest(tmp_path):
    result = _in_a_tiny_file_system(
        tmp_path, "64k", f"mkdir $FS/run && head -c 100000 /dev/zero > $FS/fill 2>/dev/null; "
        f"{sys.executable} -m handeye_hal.cli run {SCENARIOS / 'quickstart.toml'} "
        "--out $FS/run --no-progress")
    assert result.returncode == 2, result.stderr
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "No space left on device" in lines[0], result.stderr
    assert not (tmp_path / "copy" / "run" / "manifest.json").exists()


def test_a_read_only_file_system_is_one_clear_line(tmp_path):
    result = _in_a_tiny_file_system(
        tmp_path, "64k", f"{sys.executable} -m handeye_hal.cli run "
        f"{SCENARIOS / 'quickstart.toml'} --out $FS/run --no-progress", read_only=True)
    assert result.returncode == 2
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "cannot create the run directory" in lines[0]
    assert "Read-only file system" in lines[0]


def test_two_runs_on_one_directory_never_both_proceed(tmp_path):
    for attempt in range(5):
        out = tmp_path / f"race{attempt}"
        runs = [subprocess.Popen(
            [sys.executable, "-m", "handeye_hal.cli", "run", str(SCENARIOS / "quickstart.toml"),
             "--set", "duration=1.0", "--out", str(out), "--no-progress"],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for _ in range(2)]
        results = [(p.wait(timeout=60), p.stderr.read()) for p in runs]
        for p in runs:
            p.stdout.close()
            p.stderr.close()
        codes = sorted(code for code, _ in results)
        assert codes == [0, 2], results
        assert any("already holds a run" in err for _, err in results)
        assert load_log(out).rows == 50  # one run's log, whole
