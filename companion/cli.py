"""`chaos-patrol` command line: one sub-command per module in companion.commands."""

from __future__ import annotations

import argparse
import importlib
import sys

from companion.errors import MissionError

# Each module provides `add_parser(subparsers)` and `run(args) -> int`.
COMMANDS = ("check", "plan", "run", "sim", "report", "compare")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="chaos-patrol", description=__doc__.splitlines()[0])
    subparsers = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMANDS:
        module = importlib.import_module(f"companion.commands.{name}")
        sub = module.add_parser(subparsers)
        sub.set_defaults(handler=module.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.handler(args)
    except MissionError as exc:
        print(f"chaos-patrol: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
