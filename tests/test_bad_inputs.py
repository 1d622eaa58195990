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
    return {"file": root / "file", "empty-dir": root / "empty-dir",
            "finished-run": root / "finished-run", "no-such-dir": root / "nowhere",
            "deeply-nested.toml": root / "deeply-nested.toml",
            "sweep-unknown-key.toml": CORPUS / "sweep-unknown-key.toml", "root": root}


def _argv(case, places, tmp_path):
    args = [str(places[a[1:]]) if a.startswith("@") else a for a in case.get("args", [])]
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
    assert len(CASES) >= 70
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
