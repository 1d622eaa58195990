"""Shared fixtures: every device created in a test must be closed by its end."""

from __future__ import annotations

import weakref
from collections.abc import Iterator
from pathlib import Path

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


@pytest.fixture
def scenario_file(tmp_path: Path):  # type: ignore[no-untyped-def]
    """Write a scenario from text and return its path."""

    def write(text: str, name: str = "scenario.toml") -> Path:
        path = tmp_path / name
        path.write_text(text)
        return path

    return write
