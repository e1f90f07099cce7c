"""Command-line interface (L3). Each subcommand lives in its own module with a
``register(subparsers)`` function that adds its parser and sets ``func``."""

from __future__ import annotations

import argparse
import importlib
import logging
import signal
import sys
import threading
from pathlib import Path
from typing import Sequence

__all__ = ["main", "build_parser"]

# Subcommand modules, in help order. Each defines register(subparsers).
_COMMANDS = ("_run", "_batch", "_report", "_demo", "_vocab", "_detect", "_sim", "_ros1", "_ros2")


class CLIError(Exception):
    """An error to report to the user in one line, with exit status 2."""


def make_output_dir(out: Path) -> Path:
    """Create the output folder ``out`` (and its parents); a failure is a CLIError naming it."""
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise CLIError(f"cannot create output folder {str(out)!r}: {exc.strerror}") from exc
    return out


def build_parser() -> argparse.ArgumentParser:
    from .. import __version__

    parser = argparse.ArgumentParser(prog="hybridfocus", description="Curiosity for robots.")
    parser.add_argument("--version", action="version", version=f"hybridfocus {__version__}")
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more log output (-vv for debug)")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in _COMMANDS:
        importlib.import_module(f"{__name__}.{name}").register(sub)
    return parser


class Terminated(KeyboardInterrupt):
    """SIGTERM, handled as Ctrl-C is (outputs closed, summary written), exit status 143."""


def _on_sigterm(signum: int, frame: object) -> None:
    raise Terminated()


def main(argv: Sequence[str] | None = None) -> int:
    if threading.current_thread() is not threading.main_thread():
        return _main(argv)
    previous = signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        return _main(argv)
    finally:
        signal.signal(signal.SIGTERM, previous)


def _main(argv: Sequence[str] | None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    args._argv = list(sys.argv[1:] if argv is None else argv)  # the command line as given (batch passes it on)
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
    except KeyboardInterrupt as exc:
        term = isinstance(exc, Terminated)
        logging.getLogger("hybridfocus").error("%s; outputs written so far are kept", "terminated (SIGTERM)" if term else "interrupted")
        return 143 if term else 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
