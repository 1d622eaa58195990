"""FMI 2.0 co-simulation export of the SoftArm plant, built with pythonfmu.

The FMU runs this package's own :class:`~handeye_plants.softarm.SoftArmPlant` (no second
model): pythonfmu's binary embeds the importing Python, which must have handeye-plants
installed (see ``docs/fmu.md``). FMI 2.0 with pythonfmu rather than FMI 3.0 with
pythonfmu3: FMI 2.0 co-simulation is what nearly every importing tool supports today, and
this plant needs nothing that only FMI 3.0 has (arrays, clocks, intermediate updates).

Variables (units in ``modelDescription.xml``):

- inputs: ``<joint>.agonist.p_set``, ``<joint>.antagonist.p_set`` [Pa]
- parameters: ``payload`` [kg], ``supply_pressure`` [Pa], ``hysteresis``, ``creep``
  (Boolean), ``thermal_drift_rate`` [1/s], ``integration_step`` [s]
- outputs: ``<joint>.theta`` [rad], ``<joint>.omega`` [rad/s], ``<joint>.agonist.p``,
  ``<joint>.antagonist.p`` [Pa], ``gripper.x``, ``gripper.y``, ``gripper.z`` [m]

Each communication step is cut into sub-steps of at most ``MAX_SUBSTEP`` so that the
slow rubber states are updated as often whatever step the importer uses (1 ms to 100 ms
and more are fine).
"""

from __future__ import annotations

import math
import shutil
import sys
import tempfile
import textwrap
import weakref
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import Any
from xml.etree import ElementTree

import numpy as np
from pythonfmu import Boolean, DefaultExperiment, Fmi2Causality, Fmi2Slave, Fmi2Variability, Real
from pythonfmu.builder import FmuBuilder
from pythonfmu.enums import Fmi2Initial, Fmi2Status

from handeye_hal.errors import HandeyeError
from handeye_plants.softarm.parameters import ACTIVE_BY_COUNT, JOINTS, gripper_position

__all__ = ["MAX_SUBSTEP", "SoftArmSlave", "export_fmu", "hold_module_dict"]

MAX_SUBSTEP = 0.01
"""Longest plant step inside one communication step [s]."""

UNITS: dict[str, dict[str, int]] = {  # SI base-unit exponents, as FMI 2.0 wants them
    "Pa": {"kg": 1, "m": -1, "s": -2},
    "rad": {"rad": 1},
    "rad/s": {"rad": 1, "s": -1},
    "m": {"m": 1},
    "kg": {"kg": 1},
    "s": {"s": 1},
    "1/s": {"s": -1},
}


# pythonfmu 0.7.0's C++ wrapper releases a *borrowed* reference to the entry module's
# dictionary each time it instantiates the slave (findClass: Py_DECREF(pGlobals)), so the
# second instance in a process finds the dictionary freed: "module has no attribute" or a
# heap corruption (PythonFMU issue #228, open). The generated entry module holds one
# reference from its import (before the first instantiation) and every instance adds one
# (for the next), which balances it.
_MODULE_DICT_REFS: list[dict[str, Any]] = []


def hold_module_dict(namespace: dict[str, Any]) -> None:
    """Keep one more reference to an FMU entry module's globals (see above)."""
    _MODULE_DICT_REFS.append(namespace)


class SoftArmSlave(Fmi2Slave):
    """The co-simulation slave; :func:`export_fmu` subclasses it with the joint count."""

    author = "handeye-hal"
    description = "Bridgestone SoftArm FAS-501 rubbertuator arm (handeye-plants, exudyn)"
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=10.0, step_size=0.02)
    joints = 1

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        module = sys.modules.get(type(self).__module__)
        if module is not None:
            hold_module_dict(vars(module))
        active = ACTIVE_BY_COUNT[self.joints]
        self.joint_names = [JOINTS[i].name for i in active]
        self.channels = [f"{j}.{side}" for j in self.joint_names
                         for side in ("agonist", "antagonist")]
        self.plant: Any = None
        self.units: dict[str, str] = {}
        self.parameters: dict[str, Any] = {
            "payload": 0.0, "supply_pressure": 6.0e5, "hysteresis": True, "creep": True,
            "thermal_drift_rate": 0.0, "integration_step": 5e-3}
        self.inputs = {f"{c}.p_set": 2.2e5 for c in self.channels}
        tip = gripper_position(np.zeros(len(JOINTS)))
        self._stale_joints = self._stale_gripper = False  # see _mark_outputs_stale
        self.outputs: dict[str, float] = {
            **{f"{j}.theta": 0.0 for j in self.joint_names},
            **{f"{j}.omega": 0.0 for j in self.joint_names},
            **{f"{c}.p": 2.2e5 for c in self.channels},
            "gripper.x": float(tip[0]), "gripper.y": float(tip[1]), "gripper.z": float(tip[2])}
        for channel in self.channels:
            self._real(f"{channel}.p_set", "Pa", f"pressure set-point of {channel}",
                       self.inputs, Fmi2Causality.input, Fmi2Variability.continuous, None)
        described = {
            "payload": ("kg", "mass in the gripper, 0-3 kg"),
            "supply_pressure": ("Pa", "supply pressure: the highest tube pressure"),
            "thermal_drift_rate": ("1/s", "growth rate of the tube pair's asymmetry"),
            "integration_step": ("s", "step of the arm's RK67 integrator"),
        }
        for name, (unit, text) in described.items():
            self._real(name, unit, text, self.parameters, Fmi2Causality.parameter,
                       Fmi2Variability.fixed, Fmi2Initial.exact)
        for name, text in (("hysteresis", "the rubber's direction-dependent diameter"),
                           ("creep", "slow settling after pressure changes")):
            self.register_variable(Boolean(
                name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed,
                initial=Fmi2Initial.exact, description=f"switch: {text}",
                getter=_getter(self.parameters, name), setter=_setter(self.parameters, name)))
        for j in self.joint_names:
            self._real(f"{j}.theta", "rad", f"angle of joint {j}", self.outputs,
                       Fmi2Causality.output, Fmi2Variability.continuous, Fmi2Initial.calculated)
            self._real(f"{j}.omega", "rad/s", f"angular velocity of joint {j}", self.outputs,
                       Fmi2Causality.output, Fmi2Variability.continuous, Fmi2Initial.calculated)
        for channel in self.channels:
            self._real(f"{channel}.p", "Pa", f"tube pressure of {channel}", self.outputs,
                       Fmi2Causality.output, Fmi2Variability.continuous, Fmi2Initial.calculated)
        for axis in "xyz":
            self._real(f"gripper.{axis}", "m", f"gripper centre, base-frame {axis}",
                       self.outputs, Fmi2Causality.output, Fmi2Variability.continuous,
                       Fmi2Initial.calculated)

    def _real(self, name: str, unit: str, text: str, store: dict[str, Any],
              causality: Fmi2Causality, variability: Fmi2Variability,
              initial: Fmi2Initial | None) -> None:
        self.units[name] = unit
        writable = causality in (Fmi2Causality.input, Fmi2Causality.parameter)
        getter = _getter(store, name) if writable else _output_getter(weakref.ref(self), name)
        self.register_variable(Real(
            name, causality=causality, variability=variability, initial=initial,
            description=f"{text} [{unit}]", getter=getter,
            setter=_setter(store, name) if writable else None), nested=False)

    # -- FMI calls ----------------------------------------------------------------------
    def exit_initialization_mode(self) -> None:
        """Build the plant from the parameters; bad values fail here, with a logged reason."""
        from handeye_plants.softarm.plant import SoftArmPlant

        p = self.parameters
        try:
            self.plant = SoftArmPlant(
                joints=self.joints, payload=float(p["payload"]),
                supply_pressure=float(p["supply_pressure"]), hysteresis=bool(p["hysteresis"]),
                creep=bool(p["creep"]), thermal_drift_rate=float(p["thermal_drift_rate"]),
                integration_step=float(p["integration_step"]),
                initial_pressure=min(2.2e5, float(p["supply_pressure"])))
        except HandeyeError as exc:
            self._report(f"rejected parameters: {exc}")
            raise
        self.plant.devices.valves.activate()
        self._mark_outputs_stale()

    def do_step(self, current_time: float, step_size: float) -> bool:
        if self.plant is None:
            self._report("do_step before initialisation")
            return False
        try:
            self.plant.devices.valves.set_pressures(
                [self.inputs[f"{c}.p_set"] for c in self.channels])
            steps = max(1, math.ceil(step_size / MAX_SUBSTEP - 1e-9))
            for _ in range(steps):
                self.plant.step(step_size / steps)
        except HandeyeError as exc:
            self._report(f"t = {current_time:.6g} s: {exc}")
            self._mark_outputs_stale()
            self._refresh_outputs()  # the outputs show where the failed step stopped
            return False
        self._mark_outputs_stale()
        return True

    def _report(self, message: str) -> None:
        """An error, to the importer's logger and to standard error: an importer that
        attached no logger (or filters it) still shows why a call failed."""
        self.log(message, Fmi2Status.error)
        print(f"{self.instance_name}: {message}", file=sys.stderr, flush=True)

    def terminate(self) -> None:
        if self.plant is not None:
            self._refresh_outputs()  # the outputs stay readable after termination
            self.plant.close()
            self.plant = None

    def __del__(self) -> None:
        # fmi2Reset replaces the Python slave without terminating it: release its plant
        self.terminate()

    def _mark_outputs_stale(self) -> None:
        """After the plant moved: :meth:`_output` computes the outputs when the importer
        first asks, the gripper's forward kinematics only if it asks for the gripper."""
        self._stale_joints = self._stale_gripper = True

    def _refresh_outputs(self) -> None:
        """Compute every stale output now (before the plant goes away or is left mid-step)."""
        self._output("gripper.x")

    def _output(self, name: str) -> float:
        if self.plant is not None and self._stale_joints:
            truth = self.plant.joint_truth()
            for i, j in enumerate(self.joint_names):
                self.outputs[f"{j}.theta"] = float(truth["q"][i])
                self.outputs[f"{j}.omega"] = float(truth["dq"][i])
            for k, channel in enumerate(self.channels):
                self.outputs[f"{channel}.p"] = float(truth["p"][k])
            self._stale_joints = False
        if self.plant is not None and self._stale_gripper and name.startswith("gripper."):
            for axis, value in zip("xyz", self.plant.gripper_position(), strict=True):
                self.outputs[f"gripper.{axis}"] = float(value)
            self._stale_gripper = False
        return float(self.outputs[name])


def _getter(store: dict[str, Any], name: str) -> Callable[[], Any]:
    return lambda: store[name]


def _output_getter(slave: weakref.ref[SoftArmSlave], name: str) -> Callable[[], float]:
    # a weak reference: fmi2Reset drops the slave, whose __del__ must release its plant
    return lambda: slave()._output(name)  # type: ignore[union-attr]


def _setter(store: dict[str, Any], name: str) -> Callable[[Any], None]:
    def set_value(value: Any) -> None:
        store[name] = value

    return set_value


def export_fmu(joints: int = 1, output: str | Path = "SoftArm.fmu") -> Path:
    """Build ``SoftArm.fmu`` (FMI 2.0 co-simulation) for 1, 3 or 5 active joints.

    Returns the path of the written FMU. Units and initial unknowns are added to
    ``modelDescription.xml`` after pythonfmu's build, which does not write them.
    """
    if joints not in ACTIVE_BY_COUNT:
        raise ValueError(f"joints must be 1, 3 or 5, got {joints}")
    output = Path(output)
    if output.suffix != ".fmu":
        raise ValueError(f"the output file must end in .fmu, got {str(output)!r}")
    model = output.stem.replace("-", "_")
    if not model.isidentifier():
        raise ValueError(f"{output.name!r}: the file name must be a Python identifier + .fmu")
    with tempfile.TemporaryDirectory() as work:
        script = Path(work) / f"{model}.py"
        script.write_text(textwrap.dedent(f'''
            """SoftArm FMU entry point generated by handeye-plants."""
            from handeye_plants.softarm.fmu import SoftArmSlave, hold_module_dict

            hold_module_dict(globals())  # works around PythonFMU issue #228


            class {model}(SoftArmSlave):
                joints = {joints}
        '''))
        # resources/requirements.txt: what `pythonfmu deploy` installs into the importer's
        # environment (the slave imports handeye_plants from there)
        requirements = Path(work) / "requirements.txt"
        requirements.write_text(f"handeye-plants[fmu]>={_version()}\n")
        built = FmuBuilder.build_FMU(script, dest=work, project_files={requirements})
        _complete_model_description(Path(built), _variable_units(joints))
        output.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(built, output)
    return output


def _version() -> str:
    import importlib.metadata

    try:
        return importlib.metadata.version("handeye-plants")
    except importlib.metadata.PackageNotFoundError:
        return "0"


def _variable_units(joints: int) -> dict[str, str]:
    """Unit of every Real variable of the slave for ``joints`` joints."""
    probe = type("Probe", (SoftArmSlave,), {"joints": joints})(instance_name="probe")
    return dict(probe.units)


def _complete_model_description(fmu: Path, units: dict[str, str]) -> None:
    """Add what pythonfmu's build leaves out of ``modelDescription.xml``: the
    ``UnitDefinitions`` and ``unit=`` attributes, and the ``InitialUnknowns`` (the outputs,
    which are calculated during initialisation)."""
    with zipfile.ZipFile(fmu) as archive:
        members = {name: archive.read(name) for name in archive.namelist()}
    root = ElementTree.fromstring(members["modelDescription.xml"])
    definitions = ElementTree.Element("UnitDefinitions")
    for name, exponents in UNITS.items():
        unit = ElementTree.SubElement(definitions, "Unit", name=name)
        ElementTree.SubElement(unit, "BaseUnit", {k: str(v) for k, v in exponents.items()})
    position = [child.tag for child in root].index("CoSimulation") + 1
    root.insert(position, definitions)
    initial_unknowns = []
    for index, variable in enumerate(root.iter("ScalarVariable"), start=1):
        real = variable.find("Real")
        if real is not None and variable.get("name") in units:
            real.set("unit", units[variable.attrib["name"]])
        if variable.get("causality") == "output":
            initial_unknowns.append(index)
    structure = root.find("ModelStructure")
    if structure is not None and initial_unknowns and structure.find("InitialUnknowns") is None:
        unknowns = ElementTree.SubElement(structure, "InitialUnknowns")
        for index in initial_unknowns:
            ElementTree.SubElement(unknowns, "Unknown", index=str(index))
    members["modelDescription.xml"] = ElementTree.tostring(root, encoding="utf-8",
                                                           xml_declaration=True)
    with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as archive:
        for name, data in members.items():
            archive.writestr(name, data)
