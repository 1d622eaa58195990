"""The SoftArm FMU: built by the CLI, validated by fmpy, reproducing the in-process plant."""

import shutil
import zipfile
from xml.etree import ElementTree

import numpy as np
import pytest

fmpy = pytest.importorskip("fmpy", reason="the FMU tests need handeye-plants[fmu]")
from fmpy import extract, read_model_description, simulate_fmu  # noqa: E402
from fmpy.fmi2 import FMU2Slave  # noqa: E402
from fmpy.validation import validate_fmu  # noqa: E402

from handeye_hal.cli import main  # noqa: E402
from handeye_plants.softarm import SoftArmPlant  # noqa: E402
from handeye_plants.softarm.fmu import MAX_SUBSTEP  # noqa: E402

STEP = 0.02


@pytest.fixture(scope="module")
def fmu(tmp_path_factory):
    path = tmp_path_factory.mktemp("fmu") / "SoftArm.fmu"
    assert main(["fmu", "export", "softarm", "--joints", "1", "-o", str(path)]) == 0
    return path


def pressure_table(duration, dt, hold=0.1):
    """Inputs at every communication point; they change every `hold` seconds."""
    t = np.round(np.arange(0.0, duration + dt / 2, dt), 9)
    level = 0.9e5 * np.sin(np.floor(t / hold + 1e-9) * hold * 2.0)
    return np.array(list(zip(t, 2.2e5 + level, 2.2e5 - level, strict=True)),
                    dtype=[("time", float), ("j2.agonist.p_set", float),
                           ("j2.antagonist.p_set", float)])


def reference(table, dt, payload=0.0):
    """The in-process plant stepped as the FMU steps it (sub-steps of at most 10 ms)."""
    plant = SoftArmPlant(joints=1, payload=payload)
    steps = max(1, int(np.ceil(dt / MAX_SUBSTEP - 1e-9)))
    theta = [plant.truth()["q"][0]]
    for row in table[:-1]:
        plant.command_pressures(np.array([row[1], row[2]]))
        for _ in range(steps):
            plant.step(dt / steps)
        theta.append(plant.truth()["q"][0])
    plant.close()
    return np.array(theta)


def test_fmu_validates_and_describes_its_variables(fmu):
    assert validate_fmu(str(fmu)) == []
    description = read_model_description(str(fmu))
    assert description.fmiVersion == "2.0"
    assert description.defaultExperiment.stepSize == "0.02"
    names = {v.name: v for v in description.modelVariables}
    assert names["j2.agonist.p_set"].causality == "input"
    assert names["payload"].causality == "parameter"
    assert names["j2.theta"].causality == "output"
    root = ElementTree.fromstring(zipfile.ZipFile(fmu).read("modelDescription.xml"))
    units = {u.get("name") for u in root.iter("Unit")}
    for variable in root.iter("ScalarVariable"):
        real = variable.find("Real")
        if real is not None:
            assert real.get("unit") in units, variable.get("name")


def test_simulation_reproduces_the_in_process_plant(fmu):
    table = pressure_table(3.0, STEP)
    result = simulate_fmu(str(fmu), stop_time=3.0, step_size=STEP, output_interval=STEP,
                          input=table, start_values={"payload": 1.0})
    expected = reference(table, STEP, payload=1.0)
    np.testing.assert_allclose(result["j2.theta"], expected, atol=1e-9)  # rad
    assert np.ptp(result["j2.theta"]) > 0.1


@pytest.mark.parametrize("dt", [0.001, 0.005, 0.05, 0.1])
def test_communication_steps_from_1_to_100_ms_agree(fmu, dt):
    table = pressure_table(2.0, dt)
    result = simulate_fmu(str(fmu), stop_time=2.0, step_size=dt, output_interval=dt,
                          input=table)
    fine = simulate_fmu(str(fmu), stop_time=2.0, step_size=0.001, output_interval=0.001,
                        input=pressure_table(2.0, 0.001))
    assert np.all(np.isfinite(result["j2.theta"]))
    # the same instants of both runs; inputs change every 100 ms, so both see the same input
    common = np.interp(result["time"], fine["time"], fine["j2.theta"])
    np.testing.assert_allclose(result["j2.theta"], common, atol=2e-3)  # rad


def test_bad_parameters_are_rejected_at_initialisation(fmu):
    with pytest.raises(Exception, match=r"(?i)exitInitializationMode|status 3|error"):
        simulate_fmu(str(fmu), stop_time=0.1, step_size=STEP, start_values={"payload": 5.0})


def test_a_bad_parameter_says_why_without_a_logger(fmu):
    """An importer that attaches no logger (fmpy's default without debug logging) still
    sees the reason, on standard error."""
    import subprocess
    import sys

    code = ("from fmpy import simulate_fmu\n"
            f"simulate_fmu({str(fmu)!r}, stop_time=0.1, step_size=0.02, "
            "start_values={'payload': 5.0})\n")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            check=False, timeout=300)
    assert result.returncode != 0
    assert "rejected parameters" in result.stderr and "payload" in result.stderr, \
        result.stderr[-2000:]


def test_pythonfmu_deploy_installs_the_declared_requirements(fmu):
    """docs/fmu.md's command: the FMU ships resources/requirements.txt (handeye-plants),
    which this environment already satisfies, so pip installs nothing and succeeds."""
    import subprocess
    import sys

    with zipfile.ZipFile(fmu) as archive:
        assert archive.read("resources/requirements.txt").decode().startswith(
            "handeye-plants[fmu]>=")
    result = subprocess.run([sys.executable, "-m", "pythonfmu", "deploy", "-f", str(fmu)],
                            capture_output=True, text=True, check=False, timeout=600)
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]


def test_the_examples_of_docs_fmu_run(fmu, tmp_path):
    import subprocess
    import sys

    from ..conftest import REPO

    text = (REPO / "docs" / "fmu.md").read_text()
    shell = text[text.index("```sh\n") + 6:]
    shell = shell[:shell.index("```")].split("#")[0].split()
    assert shell[:3] == ["handeye", "fmu", "export"]
    exported = subprocess.run([sys.executable, "-m", "handeye_hal.cli", *shell[1:]],
                              cwd=tmp_path, capture_output=True, text=True, check=False)
    assert exported.returncode == 0, exported.stderr
    code = text[text.index("```python\n") + 10:]
    code = code[:code.index("```")]
    result = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True,
                            text=True, check=False, timeout=600)
    assert result.returncode == 0 and "deg" in result.stdout, result.stderr[-2000:]


def test_two_instances_run_side_by_side_and_reset(fmu, tmp_path):
    unzipped = extract(str(fmu), str(tmp_path / "unzipped"))
    description = read_model_description(unzipped)
    refs = {v.name: v.valueReference for v in description.modelVariables}

    def instance(name, payload):
        slave = FMU2Slave(guid=description.guid, unzipDirectory=unzipped,
                          modelIdentifier=description.coSimulation.modelIdentifier,
                          instanceName=name)
        slave.instantiate()
        slave.setupExperiment(startTime=0.0)
        slave.enterInitializationMode()
        slave.setReal([refs["payload"]], [payload])
        slave.exitInitializationMode()
        return slave

    def run(slaves, steps=50):
        for k in range(steps):
            for slave in slaves:
                slave.setReal([refs["j2.agonist.p_set"], refs["j2.antagonist.p_set"]],
                              [3.0e5, 1.4e5])
                slave.doStep(currentCommunicationPoint=k * STEP, communicationStepSize=STEP)
        return [slave.getReal([refs["j2.theta"]])[0] for slave in slaves]

    light, heavy = instance("light", 0.0), instance("heavy", 3.0)
    together = run([light, heavy])
    assert together[0] > together[1] + 0.01  # the payload pulls the heavy arm back
    alone = instance("alone", 0.0)
    assert run([alone]) == [together[0]]  # unaffected by the other instance
    alone.reset()
    alone.setupExperiment(startTime=0.0)
    alone.enterInitializationMode()
    alone.exitInitializationMode()
    assert run([alone]) == [together[0]]  # reset starts over
    for slave in (light, heavy, alone):
        slave.terminate()
        slave.freeInstance()
    shutil.rmtree(unzipped, ignore_errors=True)
