"""Saving and loading a controller's learned state with a run: atomically, and checked.

A run saves into a temporary directory of its own and renames it to ``learned/`` only
once the state is complete, so no run ever leaves half a state that a later ``--learned``
would accept. ``learned/origin.json`` says how the run that saved it ended; loading a
state of a run that did not complete is allowed, with a warning. A directory that does not
hold a valid state is refused with one clear error, never a traceback.
"""

from __future__ import annotations

import json
import logging
import os
import shutil
import tempfile
from pathlib import Path

from handeye_hal.controller import Controller, LearnedState
from handeye_hal.errors import ConfigError, HandeyeError

__all__ = ["load_learned", "save_learned"]

log = logging.getLogger(__name__)


def save_learned(controller: LearnedState, directory: Path, status: str) -> None:
    """Write the state into ``directory`` (which must not exist) in one rename."""
    directory = Path(directory)
    tmp = Path(tempfile.mkdtemp(dir=directory.parent, prefix=".learned-"))
    try:
        controller.save_learned(tmp)
        (tmp / "origin.json").write_text(json.dumps({"run_status": status}) + "\n")
        os.replace(tmp, directory)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def load_learned(controller: Controller, directory: Path) -> None:
    """Start ``controller`` from the state in ``directory``.

    Raises
    ------
    ConfigError
        The controller keeps no learned state, the directory holds none, or what it
        holds is not a valid state of this controller (the message says what is wrong).
    """
    directory = Path(directory)
    if not isinstance(controller, LearnedState):
        raise ConfigError(f"controller {type(controller).__name__} keeps no learned state, so "
                          f"{str(directory)!r} cannot be loaded; leave out --learned")
    if not (directory / "state.json").is_file():
        raise ConfigError(f"no learned state in {str(directory)!r} (expected state.json and "
                          "state.npz, as in the learned/ directory of a run)")
    try:
        origin = json.loads((directory / "origin.json").read_text())
        status = origin.get("run_status")
    except (OSError, ValueError, AttributeError):
        status = None
    if status not in (None, "completed"):
        log.warning("the learned state in %s is of a run that ended %s", directory, status)
    try:
        controller.load_learned(directory)
    except HandeyeError:
        raise
    except (KeyError, ValueError, TypeError, IndexError, OSError, EOFError) as exc:
        raise ConfigError(f"{str(directory)!r} does not hold a valid learned state of "
                          f"{type(controller).__name__}: {type(exc).__name__}: {exc}") from exc
    log.info("controller starts from the learned state in %s", directory)
