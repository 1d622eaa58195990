import subprocess
import sys

from handeye_hal.cli import main

from ..conftest import SCENARIOS


def test_list_shows_plugins_with_distribution(capsys):
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    assert "fake-arm" in out and "handeye-hal" in out and "joint-trajectory" in out


def test_run_prints_where_outputs_are(tmp_path, capsys):
    out_dir = tmp_path / "run"
    code = main(["run", str(SCENARIOS / "quickstart.toml"), "--out", str(out_dir),
                 "--set", "duration=1.0", "--no-progress"])
    assert code == 0
    out = capsys.readouterr().out
    assert "completed: 50 ticks" in out and str(out_dir) in out
    assert (out_dir / "metrics.json").exists()


def test_bad_input_is_one_line_without_traceback(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "x"\nduration = 1\nperiod = 0.1\n[plant]\nname = "fake-arn"\n'
                   '[controller]\nname = "joint-p"\n[task]\nname = "joint-trajectory"\n')
    assert main(["run", str(bad), "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "did you mean 'fake-arm'" in err
    assert "Traceback" not in err


def test_learned_state_for_a_controller_without_one_is_refused(tmp_path, capsys):
    code = main(["run", str(SCENARIOS / "quickstart.toml"), "--out", str(tmp_path / "r"),
                 "--learned", str(tmp_path), "--no-progress"])
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert "keeps no learned state" in err and "--learned" in err
    assert (tmp_path / "r" / "run.log").exists()  # the failed run still leaves its log


def test_debug_flag_shows_traceback(tmp_path):
    result = subprocess.run(
        [sys.executable, "-m", "handeye_hal.cli", "--debug", "run", str(tmp_path / "none.toml")],
        capture_output=True, text=True, check=False)
    assert result.returncode != 0 and "Traceback" in result.stderr


def test_help_on_every_command():
    for command in (["--help"], ["run", "--help"], ["list", "--help"], ["check", "--help"]):
        result = subprocess.run([sys.executable, "-m", "handeye_hal.cli", *command],
                                capture_output=True, text=True, check=False)
        assert result.returncode == 0 and "usage: handeye" in result.stdout


def test_check_command_reports_conformance(capsys):
    assert main(["check", "fake-arm"]) == 0
    out = capsys.readouterr().out
    assert "conforms" in out and "FAIL" not in out
    assert main(["check", "fake-ram"]) == 2


def test_a_run_that_fails_reports_once_and_keeps_its_log(tmp_path):
    out = tmp_path / "run"
    result = subprocess.run(
        [sys.executable, "-m", "handeye_hal.cli", "run", str(SCENARIOS / "quickstart.toml"),
         "--out", str(out), "--set", "plant.joints=0"],
        capture_output=True, text=True, check=False)
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "plant.joints: must be >= 1" in lines[0]
    assert "must be >= 1" in (out / "run.log").read_text()
    assert '"status": "failed"' in (out / "manifest.json").read_text()
