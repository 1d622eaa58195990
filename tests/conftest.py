"""Shared fixtures: every device created in a test must be closed by its end."""

from __future__ import annotations

import contextlib
import time
import weakref
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pytest

from handeye_hal.lifecycle import Lifecycle

REPO = Path(__file__).resolve().parents[1]
SCENARIOS = REPO / "scenarios"


@pytest.fixture(autouse=True)
def all_devices_closed(monkeypatch: pytest.MonkeyPatch) -> Iterator[None]:
    """Fail a test that leaves a device (anything with the lifecycle) open."""
    created: weakref.WeakSet[Lifecycle] = weakref.WeakSet()
    original = Lifecycle.__init__

    def tracking_init(self: Lifecycle, name: str) -> None:
        original(self, name)
        created.add(self)

    monkeypatch.setattr(Lifecycle, "__init__", tracking_init)
    yield
    left_open = [d.name for d in created if not d.closed]
    for device in list(created):
        device.close()
    assert not left_open, f"devices left open: {left_open}"


@pytest.fixture(scope="session")
def soft_exploration(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A small exploration set of the soft manipulator (600 rests, about a minute), as
    soft-manipulator-explore writes it: the pre-training set of the servo scenarios."""
    from handeye_hal.runner import run_scenario
    from handeye_hal.scenario import load_scenario

    out = tmp_path_factory.mktemp("soft-explore") / "run"
    scenario = load_scenario(SCENARIOS / "soft-manipulator-explore.toml",
                             ["task.samples=600", "recording.plots=false"])
    assert run_scenario(scenario, out, progress=False).status == "completed"
    return out / "data" / "explore.npz"


@pytest.fixture
def scenario_file(tmp_path: Path):  # type: ignore[no-untyped-def]
    """Write a scenario from text and return its path."""

    def write(text: str, name: str = "scenario.toml") -> Path:
        path = tmp_path / name
        path.write_text(text)
        return path

    return write


def blob_perception(**labels: dict):  # type: ignore[no-untyped-def]
    """A perceive stage of blob perceivers by label (default: one labelled ``object``)."""
    from handeye_hal.perception import Perception
    from handeye_perception.blob import BlobPerceiver

    labels = labels or {"object": {}}
    return Perception({label: BlobPerceiver(**params) for label, params in labels.items()})


def camera_rig(plant, period: float, perception):  # type: ignore[no-untyped-def]
    """The rig description of ``plant`` with ``perception`` reset on its camera."""
    import numpy as np

    perception.reset(plant.devices.camera.intrinsics, np.random.default_rng(0))
    return plant.devices.describe(period, perception.signals())


def with_features(observation, perception):  # type: ignore[no-untyped-def]
    """``observation`` with the features ``perception`` finds in its frame."""
    import dataclasses

    return dataclasses.replace(observation, features=perception(observation.frame))


def wait_until(condition: Callable[[], bool], timeout: float = 20.0) -> bool:
    """Poll ``condition`` every 10 ms until it holds (True) or ``timeout`` s pass (False)."""
    start = time.monotonic()
    while not condition():
        if time.monotonic() - start > timeout:
            return False
        time.sleep(0.01)
    return True


@contextlib.contextmanager
def controller_on_fake_rig(factory, seed: int = 1, joints: int = 3):  # type: ignore[no-untyped-def]
    """A controller class built on the conformance checker's fake rig for it (devices
    active, its perception reset) and reset with ``seed``; closed with its plant after."""
    from handeye_hal.testing.conformance.controllers import perception_for, rig_for

    spec = getattr(factory, "conformance", {})
    plant = rig_for(factory.requires, int(spec.get("joints", joints)))
    controller = None
    try:
        for device in plant.devices.present().values():
            device.activate()
        perception = perception_for(spec.get("perception", {}))
        camera = plant.devices.camera
        perception.reset(camera.intrinsics if camera else None, np.random.default_rng(0))
        controller = factory(plant.devices.describe(0.02, perception.signals()))
        controller.reset(np.random.default_rng(seed))
        yield controller
    finally:
        if controller is not None:
            controller.close()
        plant.close()
