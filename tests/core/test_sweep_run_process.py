"""A sweep worker's run process: points run in it, its death is a failed point, and it
never outlives the worker."""

import json
import os
import subprocess
import sys
import threading
import time

import pytest

from handeye_hal.sweep.run_process import PointRunner, stop_points

from ..conftest import SCENARIOS


def request(tmp_path, name, duration):
    return {"scenario": str(SCENARIOS / "quickstart.toml"),
            "overrides": [f"duration={duration}", "recording.plots=false"], "seed": 1,
            "directory": str(tmp_path / name), "config_hash": name}


def alive(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    with open(f"/proc/{pid}/stat") as stat:  # a zombie has exited already
        return stat.read().split(") ")[-1][0] != "Z"


def test_points_run_one_after_another_in_the_same_process(tmp_path):
    runner = PointRunner()
    try:
        first = runner.run(request(tmp_path, "a", 0.5))
        pid = runner.pid
        second = runner.run(request(tmp_path, "b", 0.5))
        assert runner.pid == pid and pid != os.getpid()
    finally:
        runner.close()
    assert first["status"] == second["status"] == "completed"
    written = json.loads((tmp_path / "a" / "metrics.json").read_text())
    assert first["metrics"].keys() == written.keys()
    assert first["metrics"]["rms_error_deg"] == written["rms_error_deg"]
    assert first["wall_time"] > 0
    assert runner.pid is None


def test_a_run_process_that_dies_mid_run_fails_its_point_and_the_next_point_runs(tmp_path):
    runner = PointRunner()
    runner.run(request(tmp_path, "warm", 0.1))  # the process is up
    pid = runner.pid
    assert pid is not None
    killer = threading.Timer(1.0, os.kill, (pid, 9))
    killer.start()
    try:
        row = runner.run(request(tmp_path, "long", 3600.0))
        after = runner.run(request(tmp_path, "after", 0.5))
    finally:
        killer.cancel()
        runner.close()
    assert row["status"] == "failed"
    assert "ended with signal 9 mid-run" in row["error"]
    assert after["status"] == "completed"


def test_the_run_process_exits_at_once_when_its_worker_dies(tmp_path):
    # a stand-in for a Dask worker: it starts a long point and is killed in the middle
    code = ("import sys, threading\n"
            "from handeye_hal.sweep.run_process import PointRunner\n"
            "r = PointRunner()\n"
            f"threading.Thread(target=r.run, args=({request(tmp_path, 'p', 3600.0)!r},),"
            " daemon=True).start()\n"
            "import time\n"
            "while r.pid is None: time.sleep(0.01)\n"
            "print(r.pid, flush=True)\n"
            "time.sleep(3600)\n")
    worker = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    try:
        child = int(worker.stdout.readline())
        deadline = time.monotonic() + 60
        while not (tmp_path / "p" / "manifest.json").exists():  # the run is under way
            assert time.monotonic() < deadline, "the point never started"
            time.sleep(0.05)
        assert alive(child)
        worker.kill()
        worker.wait()
        deadline = time.monotonic() + 5
        while alive(child):
            if time.monotonic() > deadline:
                os.kill(child, 9)
                pytest.fail("the run process outlived its worker by 5 s")
            time.sleep(0.02)
    finally:
        worker.kill()
        worker.stdout.close()
    manifest = json.loads((tmp_path / "p" / "manifest.json").read_text())
    assert manifest["status"] == "running"  # cut off, its directory kept for the retry


def test_a_stopped_sweep_runs_no_more_points_and_a_later_sweep_still_does(tmp_path):
    runner = PointRunner()
    stop_points("interrupted-sweep")
    try:
        refused = runner.run({**request(tmp_path, "a", 0.5), "sweep": "interrupted-sweep"})
        later = runner.run({**request(tmp_path, "b", 0.5), "sweep": "next-sweep"})
    finally:
        runner.close()
    assert refused["status"] == "not run" and not (tmp_path / "a").exists()
    assert later["status"] == "completed"
