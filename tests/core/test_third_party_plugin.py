"""A separate package registers a controller through an entry point, as the tutorial shows.

It is built and installed (pip, no network: --no-build-isolation --no-deps) into a
temporary target directory that is put on PYTHONPATH for the subprocesses only, so the
test environment is left as it was.
"""

import os
import subprocess
import sys
import textwrap

import pytest

from ..conftest import REPO


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    root = tmp_path_factory.mktemp("thirdparty")
    pkg = root / "src" / "my_controllers"
    pkg.mkdir(parents=True)
    (root / "pyproject.toml").write_text(textwrap.dedent("""
        [build-system]
        requires = ["setuptools>=77"]
        build-backend = "setuptools.build_meta"

        [project]
        name = "my-controllers"
        version = "1.0"
        dependencies = ["handeye-hal"]

        [project.entry-points."handeye_hal.controllers"]
        bang-bang = "my_controllers.bangbang:BangBang"
    """))
    (pkg / "__init__.py").write_text("")
    # The same code as docs/writing-a-plugin.md.
    (pkg / "bangbang.py").write_text(textwrap.dedent('''
        import numpy as np

        from handeye_hal import Command, CommandMode, Controller, JointCommand
        from handeye_hal.units import Radians, RadiansPerSecond


        class BangBang(Controller):
            """Full speed towards the reference, stopping within `deadband` rad."""

            requires = frozenset({"robot"})

            def __init__(self, rig, *, speed: RadiansPerSecond = 1.0,
                         deadband: Radians = 0.01) -> None:
                super().__init__(rig)
                if speed <= 0:
                    raise ValueError(f"speed must be > 0 rad/s, got {speed}")
                self.speed, self.deadband = speed, deadband

            def reset(self, rng):
                pass

            def step(self, observation, reference):
                error = reference.q - observation.joints.q
                v = np.where(np.abs(error) > self.deadband, np.sign(error) * self.speed, 0.0)
                return Command(joints=JointCommand(CommandMode.VELOCITY, v))
    '''))
    target = root / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps",
                    "--no-build-isolation", "--target", str(target), str(root)], check=True)
    env = dict(os.environ, PYTHONPATH=str(target))
    return root, env


def test_third_party_controller_is_listed_and_runs(installed, tmp_path):
    root, env = installed
    listing = subprocess.run([sys.executable, "-m", "handeye_hal.cli", "list"], env=env,
                             capture_output=True, text=True, check=True).stdout
    assert "bang-bang" in listing and "my-controllers" in listing
    scenario = root / "bang.toml"
    scenario.write_text(textwrap.dedent("""
        name = "bang"
        duration = 3.0
        period = 0.02
        [plant]
        name = "fake-arm"
        joints = 1
        [controller]
        name = "bang-bang"
        speed_deg_s = 60
        [task]
        name = "joint-trajectory"
        amplitude_deg = 10
    """))
    out = tmp_path / "run"
    result = subprocess.run([sys.executable, "-m", "handeye_hal.cli", "run", str(scenario),
                             "--out", str(out), "--no-progress"], env=env, capture_output=True,
                            text=True, check=False, cwd=REPO)
    assert result.returncode == 0, result.stderr
    assert (out / "metrics.json").exists()
    checked = subprocess.run([sys.executable, "-m", "handeye_hal.cli", "check", "bang-bang"],
                             env=env, capture_output=True, text=True, check=False)
    assert checked.returncode == 0, checked.stdout + checked.stderr


def test_the_tutorials_session_test_runs(installed):
    """Section 4 of docs/writing-a-plugin.md, as written there."""
    _, env = installed
    text = (REPO / "docs" / "writing-a-plugin.md").read_text()
    section = text[text.index("## 4. Test it"):]
    code = section[section.index("```python\n") + 10:]
    code = code[:code.index("```")]
    result = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                            text=True, check=False)
    assert result.returncode == 0, result.stderr
