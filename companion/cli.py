"""chaos-patrol: patrol points of interest with a rover on Lorenz/Chen chaotic trajectories.

Import the yard from a ground station's files, check a mission file, ask the autopilot what it still needs
(`doctor`), plan the trajectory without a vehicle, simulate the patrol against the bundled mock rover, or run
the daemon on a rover's companion computer; `schema` gives editors the mission format.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

from companion.errors import MissionError, UsageError

# Each module provides `add_parser(subparsers)` and `run(args) -> int`, and imports what only its run needs
# (matplotlib, mavsdk, pymavlink, the planner) inside run, so `--help` and `check` start fast.
COMMANDS = ("import", "check", "doctor", "plan", "run", "sim", "report", "compare", "schema")
MODULES = {"import": "import_yard"}  # a command whose name is a Python keyword
EPILOG = "Run `chaos-patrol COMMAND --help` for a command's options. Bad input ends in one line and exit code 2."
EXIT_BROKEN_PIPE = 141  # 128 + SIGPIPE, what a shell tool killed by a closed pipe returns


class OneLineParser(argparse.ArgumentParser):
    """argparse that reports a bad command line in one line (no usage dump), like a bad mission file."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: {message}\n")


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """Defaults shown beside each option that has one."""

    def _get_help_string(self, action):
        if action.default is None or action.default is False:
            return action.help
        return super()._get_help_string(action)


class VersionAction(argparse.Action):
    """--version, reading the installed version only when asked (importlib.metadata is slow to import)."""

    def __init__(self, option_strings, dest, **kwargs):
        super().__init__(option_strings, dest, nargs=0, default=argparse.SUPPRESS,
                         help="print the installed version and exit")

    def __call__(self, parser, namespace, values, option_string=None):
        from importlib.metadata import PackageNotFoundError, version

        try:
            installed = version("chaos-patrol")
        except PackageNotFoundError:
            installed = "unknown (not installed)"
        print(f"{parser.prog} {installed}")
        parser.exit()


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(prog="chaos-patrol", description=__doc__, epilog=EPILOG, formatter_class=HelpFormatter)
    parser.add_argument("--version", action=VersionAction)
    subparsers = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMANDS:
        module = importlib.import_module(f"companion.commands.{MODULES.get(name, name)}")
        sub = module.add_parser(subparsers)
        sub.formatter_class = HelpFormatter
        sub.set_defaults(handler=module.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    try:
        args = build_parser().parse_args(argv)
    except SystemExit as exc:  # --help, --version, or a bad command line already reported in one line
        return 0 if exc.code is None else int(exc.code)
    try:
        code = args.handler(args)
        sys.stdout.flush()  # a closed pipe shows here, not in the interpreter's exit-time flush
        return code
    except (MissionError, UsageError) as exc:
        print(f"chaos-patrol: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:
        # The reader went away (`chaos-patrol check ... | head`): stop quietly, and keep Python's exit-time flush
        # of stdout from raising again.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_BROKEN_PIPE
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
