"""Scene capabilities: what a task may do to a simulated world, as small protocols.

A task reaches its world only through these and the plant's interface (``truth()``,
``adjust(name, value)`` for the quantities in ``Plant.adjustable``, ``get_state`` and
``set_state``), never through a concrete plant class, so the same task can direct a plant
in this process, behind a driver or served from another computer. A plant offers a
capability by implementing its methods and naming it in ``Plant.scene``; the plant
conformance checker checks both. A task asks for one with :func:`require_scene` (in its
``reset``), which refuses a plant without it in one line naming both.

- ``place_object``: ``place_object(x, y)``, the object's centre on the table [m];
- ``place_robot``: ``place_robot(q, dq=None, acceleration=None)``, the arm at joint angles
  ``q`` at once, a new start [rad, rad/s, rad/s²];
- ``place_hand``: ``place_hand(position)``, the arm at rest with its hand (camera
  looking down) at a position [m], its joints from the plant's own inverse kinematics;
  ``ValueError`` when out of reach;
- ``render_view``: ``render_view() -> Frame``, the camera's view of the scene as it is now,
  without advancing time;
- ``project_view``: ``view_point(pixel) -> (2,)``, the scene point [m] seen at a pixel
  [px from the image centre], and ``image_position(points)``, where scene points (K, 2)
  [m] appear (K, 2) [px].
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

from handeye_hal.arrays import FloatArray
from handeye_hal.errors import ConfigError
from handeye_hal.types import Frame

if TYPE_CHECKING:
    from handeye_hal.plant import Plant

__all__ = ["CAPABILITIES", "PlacesHand", "PlacesObject", "PlacesRobot", "ProjectsView",
           "RendersView",
           "offered", "require_adjustable", "require_scene", "scene_as"]


@runtime_checkable
class PlacesObject(Protocol):
    """``place_object``: put the object's centre at (x, y) on the table [m]."""

    def place_object(self, x: float, y: float) -> None: ...


@runtime_checkable
class PlacesRobot(Protocol):
    """``place_robot``: the arm at ``q`` at once (a new start); at rest, or moving at
    ``dq`` [rad/s] under ``acceleration`` [rad/s²] where the robot takes accelerations."""

    def place_robot(self, q: FloatArray, dq: FloatArray | None = None,
                    acceleration: FloatArray | None = None) -> None: ...


@runtime_checkable
class PlacesHand(Protocol):
    """``place_hand``: the arm at rest with its hand at ``position`` (3,) [m] in the base
    frame, the camera looking down, by the plant's inverse kinematics (a new start).
    Raises ``ValueError`` when the position is out of reach."""

    def place_hand(self, position: FloatArray) -> None: ...


@runtime_checkable
class RendersView(Protocol):
    """``render_view``: the camera's view of the scene now (e.g. to measure a goal image
    from a pose the task set up), without advancing time."""

    def render_view(self) -> Frame: ...


@runtime_checkable
class ProjectsView(Protocol):
    """``project_view``: between the camera's pixels and the scene's plane, now."""

    def view_point(self, pixel: tuple[float, float]) -> FloatArray: ...

    def image_position(self, points: FloatArray) -> FloatArray: ...


CAPABILITIES: dict[str, type[Any]] = {
    "place_object": PlacesObject, "place_robot": PlacesRobot, "place_hand": PlacesHand,
    "render_view": RendersView,
    "project_view": ProjectsView}
"""Every scene capability by name, with its protocol."""

_NAMES = {protocol: name for name, protocol in CAPABILITIES.items()}

def offered(plant: Plant | None) -> frozenset[str]:
    """The capabilities ``plant`` declares (none without a plant)."""
    return frozenset(getattr(plant, "scene", frozenset())) if plant is not None \
        else frozenset()


def scene_as(plant: Plant | None, capability: Any) -> Any:
    """``plant`` as the capability's protocol (e.g. :class:`ProjectsView`) if it offers
    it, else None."""
    name = _NAMES[capability]
    if name in offered(plant) and isinstance(plant, capability):
        return plant
    return None


def require_scene(task: str, plant: Plant | None, *capabilities: Any) -> Any:
    """``plant``, refused in one line naming the task, the plant and what is missing
    unless it offers every capability.

    Raises
    ------
    ConfigError
    """
    if plant is None:
        raise ConfigError(f"task {task} directs a simulated scene "
                          f"({', '.join(_NAMES[c] for c in capabilities)}) but the rig has "
                          "no plant; choose a plant that offers it")
    have = sorted(n for n, protocol in CAPABILITIES.items() if scene_as(plant, protocol))
    missing = [_NAMES[c] for c in capabilities if scene_as(plant, c) is None]
    if missing:
        raise ConfigError(f"task {task} needs the scene capabilities {', '.join(missing)}, "
                          f"but plant {type(plant).__name__} offers "
                          f"{', '.join(have) or 'none'}")
    return plant


def require_adjustable(task: str, plant: Plant | None, *names: str) -> Plant:
    """``plant``, refused in one line unless it lists every quantity of ``names`` in
    ``Plant.adjustable`` (the camera's turn, a payload, the object's size...).

    Raises
    ------
    ConfigError
    """
    if plant is None:
        raise ConfigError(f"task {task} changes {', '.join(names)} of a simulated plant, but "
                          "the rig has none")
    missing = [n for n in names if n not in plant.adjustable]
    if missing:
        raise ConfigError(f"task {task} changes {', '.join(missing)}, but plant "
                          f"{type(plant).__name__} can change only "
                          f"{', '.join(plant.adjustable) or 'nothing'}")
    return plant
