"""The contract between plug-ins: declared signals, the perceive stage, direct then judge."""

import json
import subprocess
import sys

import numpy as np
import pytest

from handeye_hal.controller import Controller
from handeye_hal.errors import ConfigError
from handeye_hal.perception import Perceiver
from handeye_hal.recording import load_log
from handeye_hal.rescore import rescore
from handeye_hal.runlog import RunLog, UndeclaredSignalError
from handeye_hal.runner import run_scenario, score
from handeye_hal.scenario import load_scenario, parse_scenario
from handeye_hal.signals import Signal, SignalError
from handeye_hal.tasks.trajectory import JointTrajectoryTask
from handeye_hal.types import Command, CommandMode, JointCommand

from ..conftest import REPO, SCENARIOS


def test_the_log_keeps_declared_shapes_and_units(tmp_path):
    run_scenario(load_scenario(SCENARIOS / "quickstart.toml", ["duration=0.5"]),
                 tmp_path / "run", progress=False)
    log = load_log(tmp_path / "run")
    assert log["q"].shape == (log.rows, 2) and log["t"].shape == (log.rows,)
    assert log.signal("q").labels == ("j1", "j2") and log.signal("q").unit == "rad"
    declared = json.loads((tmp_path / "run" / "log.columns.json").read_text())
    q = next(s for s in declared["signals"] if s["name"] == "q")
    assert q["shape"] == [2] and q["unit"] == "rad"
    assert log.as_columns()["q.j2"].tolist() == log["q"][:, 1].tolist()  # the CSV's columns
    assert log.is_level("u_mode", "velocity").all()  # joint-p commands velocities


class Snooping(JointTrajectoryTask):
    """Reads the controller's diagnostics without declaring it."""

    def metrics(self, log):
        return {"error": float(log["ctrl.max_abs_error"][-1])}


class Declaring(Snooping):
    reads = frozenset({"ctrl.max_abs_error"})


def test_a_task_that_reads_an_undeclared_signal_fails(tmp_path):
    run_scenario(load_scenario(SCENARIOS / "quickstart.toml", ["duration=0.5"]),
                 tmp_path / "run", progress=False)
    log = load_log(tmp_path / "run")
    with pytest.raises(UndeclaredSignalError, match=r"ctrl\.max_abs_error.*reads"):
        score(Snooping(), log)
    assert score(Declaring(), log)["error"] >= 0  # declared: allowed
    with pytest.raises(UndeclaredSignalError):
        _ = "ctrl.max_abs_error" in log.visible_to("a task", {"t"})  # asking is reading


class Undeclared(Controller):
    requires = frozenset({"robot"})

    def reset(self, rng):
        pass

    def step(self, observation, reference):
        return Command()

    def diagnostics(self):
        return {"secret": 1.0}


def scenario_with(controller, tmp_path, extra=""):
    return parse_scenario({
        "name": "t", "duration": 0.2, "period": 0.02,
        "plant": {"name": "fake-arm"}, "controller": {"name": controller},
        "task": {"name": "joint-trajectory"}, **json.loads(extra or "{}")})


def test_a_plugin_publishing_an_undeclared_signal_is_named(tmp_path):
    scenario = scenario_with("tests.core.test_contract:Undeclared", tmp_path)
    with pytest.raises(SignalError, match="controller Undeclared published undeclared "
                                          r"signals \['secret'\]"):
        run_scenario(scenario, tmp_path / "run", progress=False)
    assert (tmp_path / "run" / "manifest.json").exists()  # the failed run left its record


class Mover(JointTrajectoryTask):
    """Moves the fake arm's first joint to 0.5 rad in direct(), at t = 0.1 s."""

    def direct(self, t):
        if abs(t - 0.1) < 1e-9:
            self.scene._state.q[0] = 0.5

    def judge(self, observation, reference, command, truth):
        if abs(observation.t - 0.1) < 1e-9:
            self.seen = float(observation.joints.q[0])


def test_direct_runs_before_the_tick_is_sensed(tmp_path):
    scenario = parse_scenario({
        "name": "t", "duration": 0.2, "period": 0.02, "plant": {"name": "fake-arm"},
        "controller": {"name": "handeye_hal.testing.fake_controllers:IdleController"},
        "task": {"name": "tests.core.test_contract:Mover"}})
    from handeye_hal.rig import build

    rig = build(scenario)
    try:
        from handeye_hal.session import Session

        session = Session(rig, 0.02)
        for _ in range(10):
            session.step()
        assert rig.task.seen == 0.5  # the same tick's observation saw the change
    finally:
        rig.close()


class Spot(Perceiver):
    """Reports where it was asked to look (its attention) and the frame's number."""

    attends = True

    def signals(self):
        return (Signal("asked", "px", "attention x", ()), Signal("sequence", "1", "frame"))

    def _perceive(self, frame, attention):
        return {"asked": np.nan if attention is None else attention.centre[0],
                "sequence": float(frame.sequence)}


class Looker(Controller):
    """Asks the perceiver to look at x = sequence of the frame it saw."""

    requires = frozenset({"robot", "camera"})

    def __init__(self, rig):
        super().__init__(rig)
        rig.require_features("looker", "spot", ("asked", "sequence"), example="spot")

    def reset(self, rng):
        self.asked = []

    def step(self, observation, reference):
        from handeye_hal.types import Attention

        seen = observation.features["spot"]
        self.asked.append((float(seen["sequence"]), float(seen["asked"])))
        return Command(joints=JointCommand(CommandMode.VELOCITY, np.zeros(2)),
                       attention={"spot": Attention(np.array([seen["sequence"], 0.0]))})


def test_features_reach_the_controller_and_attention_the_perceiver(tmp_path, monkeypatch):
    from handeye_hal.registry import default_registry

    real_load = default_registry.load

    def load(kind, name):
        return Spot if (kind, name) == ("perceivers", "spot") else real_load(kind, name)

    monkeypatch.setattr(default_registry, "load", load)
    scenario = parse_scenario({
        "name": "t", "duration": 0.4, "period": 0.02,
        "plant": {"name": "fake-arm", "camera": True},
        "controller": {"name": "tests.core.test_contract:Looker"},
        "task": {"name": "joint-trajectory"}, "perception": {"spot": {"name": "spot"}}})
    run_scenario(scenario, tmp_path / "run", progress=False)
    log = load_log(tmp_path / "run")
    sequence, asked = log["features.spot.sequence"], log["features.spot.asked"]
    new = np.r_[False, np.diff(sequence) != 0]
    # every new frame is perceived with the attention the controller sent after the last one
    np.testing.assert_array_equal(asked[new], sequence[new] - 1)
    with pytest.raises(ConfigError, match=r"add a \[perception.spot\] table"):
        parse = parse_scenario({
            "name": "t", "duration": 0.4, "period": 0.02,
            "plant": {"name": "fake-arm", "camera": True},
            "controller": {"name": "tests.core.test_contract:Looker"},
            "task": {"name": "joint-trajectory"}})
        run_scenario(parse, tmp_path / "without", progress=False)


def test_a_unit_suffix_must_match_the_parameters_unit(scenario_file):
    path = scenario_file((SCENARIOS / "quickstart.toml").read_text().replace(
        "amplitude_deg = 40", "amplitude_ms = 30"))
    with pytest.raises(ConfigError, match=r"task.amplitude_ms: the suffix gives s, but "
                                          r"'amplitude' is in rad.*\(_deg\)"):
        load_scenario(path)
    with pytest.raises(ConfigError, match=r"task\.period_deg: the suffix gives rad"):
        load_scenario(SCENARIOS / "quickstart.toml", ["task.period_deg=360"])
    with pytest.raises(ConfigError, match=r"task\.metric_periods_ms: 'metric_periods' has "
                                          r"no unit"):
        load_scenario(SCENARIOS / "quickstart.toml", ["task.metric_periods_ms=3"])
    with pytest.raises(ConfigError, match="expected a finite number, got inf"):
        load_scenario(SCENARIOS / "quickstart.toml", ["task.period=inf"])


def test_a_parameter_groups_error_names_its_key():
    with pytest.raises(ConfigError, match=r"^controller.loading.match_frames: must be >= 1"):
        load_scenario(SCENARIOS / "waggon-loading.toml",
                      ["controller.loading.match_frames=0"])
    with pytest.raises(ConfigError, match=r"controller.filters.sigam_m: unknown key; did you "
                                          "mean 'sigma_m'"):
        load_scenario(SCENARIOS / "train-tracking.toml", ["controller.filters.sigam_m=1"])


def test_handeye_metrics_reproduces_the_runs_metrics(tmp_path):
    result = run_scenario(load_scenario(SCENARIOS / "quickstart.toml"), tmp_path / "run",
                          progress=False)
    (tmp_path / "run" / "metrics.json").unlink()
    assert rescore(tmp_path / "run") == result.metrics
    out = subprocess.run([sys.executable, "-m", "handeye_hal.cli", "metrics",
                          str(tmp_path / "run"), "--dry-run"], capture_output=True, text=True,
                         check=True).stdout
    assert json.loads(out) == result.metrics


def test_a_log_view_refuses_what_its_reader_does_not_read():
    log = RunLog([Signal("t", "s", "time"), Signal("ctrl.x", "1", "x")], np.zeros((3, 2)))
    view = log.visible_to("task T", {"t"})
    assert list(view) == ["t"]
    with pytest.raises(UndeclaredSignalError, match=r"task T read the signal 'ctrl\.x'"):
        view["ctrl.x"]
    with pytest.raises(UndeclaredSignalError, match="has no signal 'q'"):
        log["q"]


def test_piping_into_head_prints_no_traceback():
    command = (f"{sys.executable} -m handeye_hal.cli run {SCENARIOS / 'quickstart.toml'} "
               f"--out /dev/null/never --no-progress 2>&1 | head -c 0; "
               f"{sys.executable} -m handeye_hal.cli list | head -1")
    result = subprocess.run(["bash", "-c", command], capture_output=True, text=True,
                            cwd=REPO, check=False)
    assert "Traceback" not in result.stdout + result.stderr
    assert result.stdout.startswith("plants:")


def test_plotting_never_switches_the_process_wide_backend(tmp_path):
    script = ("import matplotlib; matplotlib.use('svg'); "
              "from handeye_hal.runner import run_scenario; "
              "from handeye_hal.scenario import load_scenario; "
              f"run_scenario(load_scenario({str(SCENARIOS / 'quickstart.toml')!r}, "
              "['duration=0.5']), "
              f"{str(tmp_path / 'run')!r}, progress=False); "
              "print(matplotlib.get_backend())")
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == "svg" and (tmp_path / "run" / "plots" / "joints.png").exists()
