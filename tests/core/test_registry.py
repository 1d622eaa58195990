import importlib.metadata

import pytest

from handeye_hal import registry as registry_module
from handeye_hal.errors import (
    DuplicatePluginError,
    MissingDependencyError,
    PluginNotFoundError,
)
from handeye_hal.registry import Registry
from handeye_hal.testing import FakeArmPlant


def test_registered_names_load_lazily():
    registry = Registry()
    assert "fake-arm" in registry.plugins("plants")
    assert registry.load("plants", "fake-arm") is FakeArmPlant
    info = registry.info("plants", "fake-arm")
    assert info.distribution == "handeye-hal"


def test_unknown_name_suggests_the_closest():
    with pytest.raises(PluginNotFoundError, match="did you mean 'fake-arm'"):
        Registry().info("plants", "fake-ram")


def test_module_class_reference():
    assert Registry().load("plants", "handeye_hal.testing.fakes:FakeArmPlant") is FakeArmPlant
    with pytest.raises(PluginNotFoundError, match="has no attribute"):
        Registry().load("plants", "handeye_hal.testing.fakes:Nope")
    with pytest.raises(PluginNotFoundError, match="not found"):
        Registry().load("plants", "no_such_module_xyz:Thing")


def test_missing_optional_dependency_names_the_extra(tmp_path, monkeypatch):
    (tmp_path / "needs_exudyn_plugin.py").write_text("import exudyn_is_missing_here\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setitem(registry_module._EXTRAS, "exudyn_is_missing_here", "handeye-plants[x]")
    with pytest.raises(MissingDependencyError, match=r"pip install 'handeye-plants\[x\]'"):
        Registry().load("plants", "needs_exudyn_plugin:Plant")


def test_duplicate_names_are_an_error(monkeypatch):
    eps = importlib.metadata.EntryPoints([
        importlib.metadata.EntryPoint("dup", "a:A", "handeye_hal.plants"),
        importlib.metadata.EntryPoint("dup", "b:B", "handeye_hal.plants"),
    ])
    monkeypatch.setattr(registry_module.importlib.metadata, "entry_points",
                        lambda group: eps if group == "handeye_hal.plants" else
                        importlib.metadata.EntryPoints([]))
    with pytest.raises(DuplicatePluginError, match="registered twice"):
        Registry().plugins("plants")
