"""Sweeps: points from a sweep file, runs on Dask, resumption, failures, lost workers."""

import contextlib
import csv
import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from handeye_hal.errors import ConfigError
from handeye_hal.sweep.engine import run_sweep, sweep_client
from handeye_hal.sweep.report import summarise, t975, write_report
from handeye_hal.sweep.spec import load_sweep

from ..conftest import REPO, SCENARIOS

pytest.importorskip("distributed")


def sweep_file(tmp_path, body, name="sweep.toml"):
    path = tmp_path / name
    path.write_text(f'scenario = "{SCENARIOS / "quickstart.toml"}"\n' + body)
    return path


def test_points_are_the_grid_times_the_seeds_each_with_its_hash(tmp_path):
    spec = load_sweep(sweep_file(tmp_path, 'seeds = { start = 1, stop = 3 }\n'
                                           '[set]\n"duration" = 0.5\n'
                                           '[grid]\n"controller.gain" = [2.0, 4.0]\n'
                                           '"plant.joints" = [1, 2]\n'))
    points = spec.points()
    assert len(points) == 2 * 2 * 2
    assert {(p.values["controller.gain"], p.values["plant.joints"], p.seed)
            for p in points} == {(g, j, s) for g in (2.0, 4.0) for j in (1, 2) for s in (1, 2)}
    assert len({p.config_hash for p in points}) == 8  # every point its own configuration
    assert points[0].name.startswith("gain=2.0,joints=1,seed=1-")
    assert "duration=0.5" in points[0].overrides
    again = load_sweep(sweep_file(tmp_path, 'seeds = [1, 2]\n[set]\n"duration" = 0.5\n'
                                            '[grid]\n"controller.gain" = [2.0, 4.0]\n'
                                            '"plant.joints" = [1, 2]\n', "b.toml")).points()
    assert [p.config_hash for p in again] == [p.config_hash for p in points]


def test_bad_sweep_files_are_refused(tmp_path):
    with pytest.raises(ConfigError, match="unknown keys"):
        load_sweep(sweep_file(tmp_path, "sedes = [1]\n"))
    with pytest.raises(ConfigError, match="seeds"):
        load_sweep(sweep_file(tmp_path, "seeds = [-1]\n"))
    with pytest.raises(ConfigError, match=r"grid\.plant\.joints"):
        load_sweep(sweep_file(tmp_path, '[grid]\n"plant.joints" = []\n'))
    with pytest.raises(ConfigError, match=r"plant\.joints: expected an integer"):
        load_sweep(sweep_file(tmp_path, '[grid]\n"plant.joints" = ["two"]\n')).points()


def test_the_confidence_interval_uses_students_t():
    assert t975(2) == pytest.approx(4.303) and t975(100) == pytest.approx(1.96)


@pytest.mark.slow
def test_a_sweep_runs_on_the_embedded_cluster_records_failures_and_resumes(tmp_path):
    spec = load_sweep(sweep_file(tmp_path, 'seeds = [1, 2]\n[set]\n"duration" = 1.0\n'
                                           '"task.joint" = 1\n'
                                           '[grid]\n"plant.joints" = [1, 2]\n'),
                      out=tmp_path / "out")
    results = run_sweep(spec, lambda: sweep_client(workers=2), progress=False)
    statuses = {(p.values["plant.joints"], p.seed): r["status"] for p, r in results}
    # one joint has no joint index 1: those points fail, with their error; the sweep goes on
    assert statuses == {(1, 1): "failed", (1, 2): "failed", (2, 1): "completed",
                        (2, 2): "completed"}
    failed = next(r for p, r in results if r["status"] == "failed")
    assert "joint index 1 does not exist" in failed["error"]
    written = write_report(spec, results)
    with (tmp_path / "out" / "results.csv").open() as handle:
        table = list(csv.DictReader(handle))
    assert len(table) == 4 and {"plant.joints", "seed", "rms_error_deg", "wall_time_s",
                                "status"} <= set(table[0])
    assert "| 2 | `rms_error_deg` | 2 |" in (tmp_path / "out" / "summary.md").read_text()
    assert (tmp_path / "out" / "plots" / "plant.joints.png") in written
    summary = [s for s in summarise(results) if s[1] == "rms_error_deg"]
    assert len(summary) == 1 and summary[0][2] == 2  # one grid point completed, two seeds
    # running the finished sweep again does no work: no cluster, no new run
    mtimes = {d: (d / "manifest.json").stat().st_mtime
              for d in (tmp_path / "out" / "runs").iterdir()}

    def no_cluster():
        raise AssertionError("a finished sweep must not start a cluster")

    fixed = load_sweep(sweep_file(tmp_path, 'seeds = [1, 2]\n[set]\n"duration" = 1.0\n'
                                            '"task.joint" = 1\n[grid]\n"plant.joints" = [2]\n',
                                  "fixed.toml"), out=tmp_path / "out")
    again = run_sweep(fixed, no_cluster, progress=False)
    assert all(r["skipped"] for _, r in again)
    assert mtimes == {d: (d / "manifest.json").stat().st_mtime for d in mtimes}


@pytest.mark.slow
def test_a_killed_worker_loses_no_finished_run_and_the_sweep_completes(tmp_path):
    # runs of about two seconds each (the SoftArm PID at ~100x real time), two at a time:
    # the kill hits one in the middle
    spec = load_sweep(sweep_file(tmp_path, 'seeds = [1, 2, 3, 4]\n[set]\n"duration" = 200.0\n'
                                           '"recording.plots" = false\n'),
                      out=tmp_path / "out")
    finished = []
    with sweep_client(workers=2) as client:
        pids = list(client.run(os.getpid).values())

        def running():
            count = 0
            for manifest in (tmp_path / "out" / "runs").glob("*/manifest.json"):
                with contextlib.suppress(OSError, ValueError):
                    count += json.loads(manifest.read_text())["status"] == "running"
            return count

        def kill_one_after_the_first_run():
            while not finished or running() < 2:  # both workers in the middle of a run
                time.sleep(0.05)
            os.kill(pids[0], signal.SIGKILL)  # a worker dies in the middle of its next run

        killer = threading.Thread(target=kill_one_after_the_first_run, daemon=True)
        killer.start()
        results = run_sweep(spec, lambda: contextlib.nullcontext(client), progress=False,
                            on_result=lambda p, r: finished.append(p.name))
    assert [r["status"] for _, r in results] == ["completed"] * 4
    first = tmp_path / "out" / "runs" / finished[0]
    assert json.loads((first / "manifest.json").read_text())["status"] == "completed"
    # the killed run's partial directory was kept aside, and the point ran again
    attempts = list((tmp_path / "out" / "attempts").iterdir())
    assert len(attempts) == 1
    assert json.loads((attempts[0] / "manifest.json").read_text())["status"] == "running"


@pytest.mark.slow
def test_a_sweep_runs_on_a_separately_started_scheduler_and_worker(tmp_path):
    scheduler_file = tmp_path / "scheduler.json"
    env = dict(os.environ, DASK_DISTRIBUTED__WORKER__DAEMON="False")
    scheduler = subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler",
                                  "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                                  "--scheduler-file", str(scheduler_file)],
                                 stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
    worker = None
    try:
        for _ in range(200):
            if scheduler_file.exists() and scheduler_file.stat().st_size:
                break
            time.sleep(0.05)
        address = json.loads(scheduler_file.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        worker = subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker",
                                   address, "--nthreads", "1", "--nworkers", "1",
                                   "--host", "127.0.0.1", "--no-dashboard"],
                                  stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                  env=env, cwd=REPO)
        path = sweep_file(tmp_path, 'seeds = [1, 2]\n[set]\n"duration" = 0.5\n')
        result = subprocess.run([sys.executable, "-m", "handeye_hal.cli", "sweep", str(path),
                                 "--out", str(tmp_path / "out"), "--scheduler", address,
                                 "--no-progress"], capture_output=True, text=True,
                                check=False, timeout=300)
        assert result.returncode == 0, result.stdout + result.stderr
        assert "2 of 2 completed" in result.stdout
        assert len(list(Path(tmp_path / "out" / "runs").iterdir())) == 2
    finally:
        for process in (worker, scheduler):
            if process is not None:
                process.terminate()
                process.wait(timeout=30)


@pytest.mark.parametrize("name", ["SIGINT", "SIGTERM", "SIGHUP"])
def test_a_signal_stops_a_sweep_its_running_points_say_so_and_none_starts(tmp_path, name):
    path = sweep_file(tmp_path, 'seeds = [1, 2, 3]\n[set]\n"duration" = 36000.0\n')
    out = tmp_path / "out"
    sweep = subprocess.Popen([sys.executable, "-m", "handeye_hal.cli", "sweep", str(path),
                              "--out", str(out), "--workers", "2", "--no-progress"],
                             stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        deadline = time.monotonic() + 120
        while len(list(out.glob("runs/*/log.csv"))) < 2:  # both workers are in a run
            assert sweep.poll() is None and time.monotonic() < deadline, "no run started"
            time.sleep(0.1)
        time.sleep(2.0)
        sweep.send_signal(getattr(signal, name))
        output, _ = sweep.communicate(timeout=60)
    finally:
        sweep.kill()
    assert sweep.returncode == 128 + getattr(signal, name), output  # 130, 143, 129
    assert f"stopped by {name}" in output
    assert "leaked semaphore" not in output
    statuses = [json.loads(m.read_text())["status"] for m in out.glob("runs/*/manifest.json")]
    assert statuses == ["interrupted", "interrupted"]  # the third point never started
    with (out / "results.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    assert sorted(row["status"] for row in rows) == ["interrupted", "interrupted", "not run"]


def test_duplicates_unbounded_sweeps_and_bad_addresses_are_refused(tmp_path):
    with pytest.raises(ConfigError, match=r"seeds \[1\] are given twice"):
        load_sweep(sweep_file(tmp_path, "seeds = [1, 1]\n"))
    with pytest.raises(ConfigError, match=r"grid\.controller\.gain: values 2\.0 are given twice"):
        load_sweep(sweep_file(tmp_path, '[grid]\n"controller.gain" = [2.0, 2.0]\n'))
    with pytest.raises(ConfigError, match="a range of 100000000 seeds; at most 10000"):
        load_sweep(sweep_file(tmp_path, "seeds = { start = 0, stop = 100000000 }\n"))
    grid = ", ".join(str(float(v)) for v in range(1, 401))
    with pytest.raises(ConfigError, match=r"12000 points .*at most 10000"):
        load_sweep(sweep_file(tmp_path, f'seeds = {{ start = 0, stop = 30 }}\n[grid]\n'
                                        f'"controller.gain" = [{grid}]\n'))
    with pytest.raises(ConfigError, match="out: expected the sweep directory"):
        load_sweep(sweep_file(tmp_path, "out = 3\n"))
    with pytest.raises(ConfigError, match="--scheduler: expected the scheduler's address"), \
            sweep_client("not a url"):
        pass
    with pytest.raises(ConfigError, match="--workers: expected at least one worker"), \
            sweep_client(workers=-2):
        pass


def test_a_diverged_run_is_counted_apart_from_the_statistics(tmp_path):
    from handeye_hal.sweep.report import classify, summarise

    spec = load_sweep(sweep_file(tmp_path, 'seeds = [1, 2, 3]\n[diverged]\n"rms_error_deg" '
                                           '= 10.0\n'))
    points = spec.points()
    rows = [{"status": "completed", "metrics": {"rms_error_deg": value}}
            for value in (1.0, 3.0, 117.0)]
    results = classify(spec, list(zip(points, rows, strict=True)))
    assert [row["status"] for _, row in results] == ["completed", "completed", "diverged"]
    assert "rms_error_deg = 117.0 beyond 10" in results[2][1]["error"]
    (summary,) = summarise(results)
    assert summary[1:4] == ("rms_error_deg", 2, 2.0)  # over the two that did not diverge
    written = write_report(spec, list(zip(points, rows, strict=True)))
    text = (spec.out / "summary.md").read_text()
    assert "1 diverged (`rms_error_deg` > 10), kept out of the statistics" in text
    assert any(p.name == "results.csv" for p in written)
    with pytest.raises(ConfigError, match="diverged: expected a table of metric = finite"):
        load_sweep(sweep_file(tmp_path, '[diverged]\n"x" = "big"\n', "bad.toml"))
