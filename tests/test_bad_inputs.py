"""The bad-input corpus (tests/bad_inputs/cases.toml): one clean line, exit 2, never a trace.

Also the nine ways a learned state can be corrupt, each refused with a line that says
which array or file is wrong.
"""

from __future__ import annotations

import json
import zipfile
from pathlib import Path

import numpy as np
import pytest
import tomllib

from handeye_hal.cli import main

from .conftest import SCENARIOS

CORPUS = Path(__file__).parent / "bad_inputs"
CASES = tomllib.loads((CORPUS / "cases.toml").read_text())["case"]


def _ids() -> list[str]:
    return [f"{i:02d}-{c.get('command', 'run')}-{c.get('file', '')}-{c['expect'][:30]}"
            for i, c in enumerate(CASES)]


@pytest.fixture(scope="module")
def places(tmp_path_factory):
    """What the ``@name`` placeholders of the cases stand for."""
    root = tmp_path_factory.mktemp("bad-inputs")
    (root / "file").write_text("in the way")
    (root / "empty-dir").mkdir()
    assert main(["run", str(CORPUS / "base.toml"), "--out", str(root / "finished-run"),
                 "--no-progress"]) == 0
    nested = "name = \"deep\"\nx = " + "{a = " * 5000 + "1" + "}" * 5000 + "\n"
    (root / "deeply-nested.toml").write_text(nested)
    made = _made_inputs(root)
    return {"file": root / "file", "empty-dir": root / "empty-dir",
            "finished-run": root / "finished-run", "no-such-dir": root / "nowhere",
            "deeply-nested.toml": root / "deeply-nested.toml",
            "sweep-unknown-key.toml": CORPUS / "sweep-unknown-key.toml", "root": root,
            **made}


def _made_inputs(root: Path) -> dict[str, Path]:
    """Broken run directories, sample files and sweep files the cases name."""
    import os
    import shutil

    made: dict[str, Path] = {}
    for name, text in (("manifest-42", "42"), ("manifest-null", "null"),
                       ("manifest-list", "[1, 2]")):
        made[name] = root / name
        shutil.copytree(root / "finished-run", made[name])
        (made[name] / "manifest.json").write_text(text)
    made["garbled-can-run"] = root / "garbled-can-run"
    shutil.copytree(root / "finished-run", made["garbled-can-run"])
    (made["garbled-can-run"] / "can.log").write_bytes(b"\x00\xff not a trace \x89\n" * 20)
    made["infinite-time-run"] = root / "infinite-time-run"
    shutil.copytree(root / "finished-run", made["infinite-time-run"])
    log = made["infinite-time-run"] / "log.csv"
    lines = log.read_text().splitlines()
    lines[-1] = "inf" + lines[-1][lines[-1].index(","):]
    log.write_text("\n".join(lines) + "\n")
    made["nonempty-dir"] = root / "nonempty-dir"
    made["nonempty-dir"].mkdir()
    (made["nonempty-dir"] / "notes.txt").write_text("mine")
    for name, arrays in (("scalar.npz", {"x": np.float64(1.0), "y": np.float64(2.0)}),
                         ("empty.npz", {"x": np.zeros((0, 3)), "y": np.zeros((0, 1))}),
                         ("huge-values.npz", {"x": np.full((10, 3), 1e300),
                                              "y": np.ones((10, 1))})):
        made[name] = root / name
        np.savez(made[name], **arrays)
    made["huge-header.npz"] = root / "huge-header.npz"
    header = {"descr": "<f8", "fortran_order": False, "shape": (10**11,)}
    with zipfile.ZipFile(made["huge-header.npz"], "w") as archive, \
            archive.open("x.npy", "w") as member:
        np.lib.format.write_array_header_1_0(member, header)
        member.write(b"\0" * 64)
    made["dev-zero.npz"] = root / "dev-zero.npz"
    os.symlink("/dev/zero", made["dev-zero.npz"])
    made["fifo.npz"] = root / "fifo.npz"
    os.mkfifo(made["fifo.npz"])
    for name, body in (("sweep-out-3.toml", "out = 3\n"),
                       ("sweep-seeds-twice.toml", "seeds = [1, 1]\n")):
        made[name] = root / name
        made[name].write_text(f'scenario = "{CORPUS / "base.toml"}"\n' + body)
    return made


def _argv(case, places, tmp_path):
    args = [str(places[a[1:]]) if a.startswith("@") else a for a in case.get("args", [])]
    args = [a.replace("{5000 digits}", "9" * 5000) for a in args]
    command = case.get("command", "run")
    if command != "run":
        return [command, *args]
    name = case["file"]
    scenario = places.get(name) or CORPUS / name
    if "--out" not in args:
        args += ["--out", str(tmp_path / "run")]
    return ["run", str(scenario), *args, "--no-progress"]


@pytest.mark.parametrize("case", CASES, ids=_ids())
def test_a_bad_input_gets_one_clear_line(case, places, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    status = main(_argv(case, places, tmp_path))
    out, err = capsys.readouterr()
    lines = [line for line in err.splitlines() if line.strip()]
    assert status == 2, (status, err)
    assert "Traceback" not in out + err
    assert len(lines) == 1 and lines[0].startswith("handeye: error: "), err
    assert case["expect"] in lines[0], lines[0]


def test_the_corpus_is_large_and_names_keys():
    assert len(CASES) >= 100
    assert sum("." in c["expect"].split(":")[0] for c in CASES) >= 40  # a key path leads


# -- corrupt learned states --------------------------------------------------------------

@pytest.fixture(scope="module")
def learned(tmp_path_factory):
    """A valid learned state of local-network on the SoftArm."""
    root = tmp_path_factory.mktemp("learned")
    assert main(["run", str(SCENARIOS / "softarm-sine-network.toml"), "--set", "duration=1.0",
                 "--out", str(root / "run"), "--no-progress"]) == 0
    return root / "run" / "learned"


def _copy(source: Path, target: Path) -> Path:
    target.mkdir(parents=True)
    for name in ("state.json", "state.npz"):
        (target / name).write_bytes((source / name).read_bytes())
    return target


def _rewrite(directory: Path, change) -> None:
    with np.load(directory / "state.npz") as data:
        arrays = {k: data[k] for k in data.files}
    change(arrays)
    np.savez(directory / "state.npz", **arrays)


def _truncated(d):
    (d / "state.npz").write_bytes((d / "state.npz").read_bytes()[:200])


def _empty(d):
    (d / "state.npz").write_bytes(b"")


def _bomb(d):
    with zipfile.ZipFile(d / "state.npz", "w", compression=zipfile.ZIP_DEFLATED) as z:
        z.writestr("j0.l0.weights.npy", b"\0" * (600 * 1024 * 1024))


CORRUPTIONS = {
    "truncated npz": (_truncated, "state.npz is not a readable .npz archive"),
    "empty npz": (_empty, "state.npz is not a readable .npz archive"),
    "wrong shape": (lambda d: _rewrite(d, lambda a: a.update(
        {"j0.l0.weights": a["j0.l0.weights"][:5]})), "'j0.l0.weights' has shape (5,)"),
    "wrong sample width": (lambda d: _rewrite(d, lambda a: a.update(
        {"j0.l0.x": np.zeros((3, 4))})), "'j0.l0.x' has shape (3, 4), expected (N, 7)"),
    "NaN samples": (lambda d: _rewrite(d, lambda a: a.update(
        {"j0.l0.x": np.full_like(a["j0.l0.x"], np.nan)})), "holds NaN"),
    "strings": (lambda d: _rewrite(d, lambda a: a.update(
        {"j0.l0.y": np.array(["a"] * len(a["j0.l0.y"]))})), "holds <U1, expected numbers"),
    "missing key": (lambda d: _rewrite(d, lambda a: a.pop("j0.l0.y")),
                    "the array 'j0.l0.y' is missing"),
    "not json": (lambda d: (d / "state.json").write_text("{oops"), "not readable JSON"),
    "expands to gigabytes": (_bomb, "expands to 629 MB"),
}


@pytest.mark.parametrize("kind", list(CORRUPTIONS))
def test_a_corrupt_learned_state_is_refused_in_one_line(kind, learned, tmp_path, capsys):
    corrupt, expect = CORRUPTIONS[kind]
    state = _copy(learned, tmp_path / "learned")
    corrupt(state)
    status = main(["run", str(SCENARIOS / "softarm-sine-network.toml"), "--set",
                   "duration=0.2", "--out", str(tmp_path / "run"), "--learned", str(state),
                   "--no-progress"])
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.strip()]
    assert status == 2 and len(lines) == 1 and "Traceback" not in err, err
    assert expect in lines[0], lines[0]
    manifest = json.loads((tmp_path / "run" / "manifest.json").read_text())
    assert manifest["status"] == "failed"  # and the run says why


def test_list_runs_goes_on_past_a_broken_directory(places, capsys):
    status = main(["list-runs", str(places["root"])])
    out = capsys.readouterr().out
    assert status == 0
    assert "unreadable" in out and "manifest-42" in out
    assert "completed" in out  # the good runs are listed too


@pytest.mark.parametrize("damage", ["columns-missing", "columns-garbage", "header-renamed",
                                    "cut-in-a-field"])
def test_check_run_says_a_run_whose_log_does_not_load_is_not_sound(places, tmp_path, damage,
                                                                 capsys):
    import shutil

    run = tmp_path / "run"
    shutil.copytree(places["finished-run"], run)
    log, columns = run / "log.csv", run / "log.columns.json"
    if damage == "columns-missing":
        columns.unlink()
    elif damage == "columns-garbage":
        columns.write_text("{garbage")
    elif damage == "header-renamed":
        text = log.read_text()
        log.write_text("time" + text[1:])
    else:  # the last row cut inside its last field, as a crash would leave it
        text = log.read_text().rstrip("\n")
        log.write_text(text[:-3])
    status = main(["check-run", str(run)])
    out = capsys.readouterr().out
    if damage == "cut-in-a-field":
        assert "MISMATCH" in out and status == 1  # the cut row is not counted
        from handeye_hal.recording import load_log

        assert load_log(run).rows == 24  # of 25: the cut one is dropped, not misread
    else:
        assert status == 1 and "the log does not load" in out, out


def test_the_manifest_is_strict_json_and_readable_by_all(places):
    import stat

    manifest = places["finished-run"] / "manifest.json"
    text = manifest.read_text()
    assert "NaN" not in text and "Infinity" not in text
    json.loads(text, parse_constant=lambda name: pytest.fail(f"{name} in the manifest"))
    assert stat.S_IMODE(manifest.stat().st_mode) == 0o644
