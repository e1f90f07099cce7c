"""Command-line interface (L3). Each subcommand lives in its own module with a
``register(subparsers)`` function that adds its parser and sets ``func``."""

from __future__ import annotations

import argparse
import importlib
import logging
import sys
from typing import Sequence

__all__ = ["main", "build_parser"]

# Subcommand modules, in help order. Each defines register(subparsers).
_COMMANDS = ("_run", "_demo", "_vocab", "_detect", "_sim", "_ros1", "_ros2")


class CLIError(Exception):
    """An error to report to the user in one line, with exit status 2."""


def build_parser() -> argparse.ArgumentParser:
    from .. import __version__

    parser = argparse.ArgumentParser(prog="hybridfocus", description="Curiosity for robots.")
    parser.add_argument("--version", action="version", version=f"hybridfocus {__version__}")
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more log output (-vv for debug)")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in _COMMANDS:
        importlib.import_module(f"{__name__}.{name}").register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    level = logging.WARNING - 10 * min(args.verbose, 2) if args.verbose else logging.INFO
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s")
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except (CLIError, FileNotFoundError, ValueError, TypeError, ImportError) as exc:
        logging.getLogger("hybridfocus").error("%s", exc)
        return 2
    except KeyboardInterrupt:
        logging.getLogger("hybridfocus").error("interrupted; outputs written so far are kept")
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
