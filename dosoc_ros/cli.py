"""The ``dosoc`` command: each subcommand lives in its own module under ``dosoc_ros.commands``.

Exit status: 0 on success, 2 for bad input (a missing file or column, an invalid
profile or model), with one line on stderr that names the problem.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

from dosoc_ros import __version__
from dosoc_ros.files import FileFormatError

#: Subcommand modules, in the order ``dosoc --help`` lists them.
COMMANDS = ("estimate", "identify", "train", "data", "profile", "bag", "benchmark", "bench")


class UsageError(Exception):
    """A bad argument combination or input the user must fix; printed without a traceback."""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="dosoc", description="DO-EKFRes state-of-charge estimation tools.")
    parser.add_argument("--version", action="version", version=f"dosoc_ros {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMANDS:
        importlib.import_module(f"dosoc_ros.commands.{name}").add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (FileFormatError, UsageError) as exc:
        print(f"dosoc {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"dosoc {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # The reader of stdout left (``dosoc data panasonic --list | head``): stop quietly, as a
        # Unix tool does, with stdout pointed away so the interpreter's final flush cannot fail.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141


if __name__ == "__main__":
    sys.exit(main())
