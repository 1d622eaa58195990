"""Arms from their descriptions: a Denavit–Hartenberg table in simmel's form
(:mod:`.dh`); ``tables/`` holds the shipped ones (OSCAR-6)."""

from pathlib import Path

from handeye_plants.arm.dh import DHTable, load_dh, parse_dh

__all__ = ["DHTable", "TABLES", "load_dh", "parse_dh"]

TABLES = Path(__file__).parent / "tables"
"""The shipped DH tables (``oscar6.toml``)."""
