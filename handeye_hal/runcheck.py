"""``handeye check-run`` and ``handeye list-runs``: what became of a run directory.

A run left at ``"running"`` by a process that is gone (SIGKILL, power loss) is reported
as ``killed``; its log holds every row flushed before (at most the last ``flush_interval``
of wall time is lost).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from handeye_hal.errors import ConfigError
from handeye_hal.manifest import read_manifest, run_state
from handeye_hal.recording import load_log

__all__ = ["RunCheck", "check_run", "find_runs"]


@dataclass(frozen=True)
class RunCheck:
    """What a run directory holds."""

    directory: Path
    state: str
    scenario: str
    ticks: int | None
    rows: int
    has_metrics: bool
    has_learned: bool
    error: str | None
    log_problem: str | None = None
    """Why the log does not load (``load_log``), or None."""

    @property
    def consistent(self) -> bool:
        """The log loads and holds as many rows as the manifest says ticks were recorded."""
        return self.log_problem is None and (self.ticks is None or self.ticks == self.rows)

    def lines(self) -> list[str]:
        out = [f"{self.directory}: {self.state} ({self.scenario})"]
        ticks = "not recorded (the run did not end)" if self.ticks is None else str(self.ticks)
        out.append(f"  log rows {self.rows}; ticks in the manifest {ticks}"
                   + ("" if self.consistent else "  MISMATCH"))
        out.append(f"  metrics.json {'yes' if self.has_metrics else 'no'}; learned/ "
                   f"{'yes' if self.has_learned else 'no'}")
        if self.log_problem:
            out.append(f"  the log does not load: {self.log_problem}")
        if self.error:
            out.append(f"  error: {self.error}")
        if self.state == "killed":
            out.append("  the process that ran it is gone; `handeye metrics` scores what the "
                       "log holds")
        return out


def _rows(directory: Path) -> int:
    try:
        with (directory / "log.csv").open(encoding="utf-8", errors="replace") as handle:
            lines = handle.read().splitlines()
    except OSError:
        return 0
    if len(lines) < 2:
        return 0
    width = lines[0].count(",")
    return sum(1 for line in lines[1:] if line.count(",") == width)


def check_run(directory: str | Path) -> RunCheck:
    """Inspect one run directory (raises ConfigError if it is none)."""
    directory = Path(directory)
    manifest = read_manifest(directory)
    ticks = manifest.get("ticks")
    problem = None
    try:
        rows = load_log(directory).rows
    except ConfigError as exc:
        problem, rows = str(exc), _rows(directory)
    error = manifest.get("error")
    return RunCheck(directory=directory, state=run_state(manifest),
                    scenario=str(manifest.get("scenario", "?")),
                    ticks=ticks if isinstance(ticks, int) and not isinstance(ticks, bool)
                    else None, rows=rows,
                    has_metrics=(directory / "metrics.json").is_file(),
                    has_learned=(directory / "learned" / "state.json").is_file(),
                    error=None if error is None else str(error), log_problem=problem)


def find_runs(root: str | Path, depth: int = 4) -> Iterator[Path]:
    """Run directories (with a manifest.json) under ``root``, sorted."""
    root = Path(root)
    if not root.is_dir():
        raise ConfigError(f"{str(root)!r} is not a directory")
    found = [p.parent for p in root.glob("**/manifest.json")
             if len(p.relative_to(root).parts) <= depth + 1 and "attempts" not in p.parts]
    yield from sorted(found)
