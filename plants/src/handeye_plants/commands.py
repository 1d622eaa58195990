"""``handeye fmu ...``: sub-commands this distribution adds to the CLI."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from handeye_hal.errors import ConfigError, MissingDependencyError

__all__ = ["register_fmu"]


def register_fmu(subparsers: Any) -> None:
    """Add ``handeye fmu export PLANT [--joints N] [-o FILE]``."""
    fmu = subparsers.add_parser("fmu", help="export a plant as an FMI 2.0 co-simulation FMU",
                                description="Export a plant as a Functional Mock-up Unit.")
    commands = fmu.add_subparsers(dest="fmu_command", metavar="COMMAND", required=True)
    export = commands.add_parser("export", help="build an FMU (FMI 2.0 co-simulation)",
                                 description="Build an FMU of the plant with pythonfmu; "
                                             "see docs/fmu.md for what the importer needs.")
    export.add_argument("plant", choices=["softarm"], help="the plant to export")
    export.add_argument("--joints", type=int, default=1, choices=[1, 3, 5],
                        help="active joints (default 1)")
    export.add_argument("-o", "--output", type=Path, default=Path("SoftArm.fmu"),
                        help="FMU file to write (default SoftArm.fmu)")
    export.set_defaults(func=_export)


def _export(args: argparse.Namespace) -> int:
    try:
        from handeye_plants.softarm.fmu import export_fmu
    except ModuleNotFoundError as exc:
        raise MissingDependencyError(
            f"FMU export needs {exc.name!r}; install it with: "
            "pip install 'handeye-plants[fmu]'") from exc
    output = Path(args.output)
    if output.is_dir() or not output.parent.is_dir():
        raise ConfigError(f"-o {str(output)!r}: expected a file name in an existing directory")
    try:
        path = export_fmu(joints=args.joints, output=output)
    except ValueError as exc:
        raise ConfigError(str(exc)) from exc
    except OSError as exc:
        raise ConfigError(f"cannot write the FMU to {str(output)!r}: {exc.strerror or exc}; "
                          "choose another -o") from exc
    print(f"wrote {path} (FMI 2.0 co-simulation, {args.joints} joint(s))")
    return 0
