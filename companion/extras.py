"""The optional parts of the install (pyproject.toml's extras) and what each brings, so that a command that
needs one that is missing says so in one line before it starts any work."""

from __future__ import annotations

import importlib.util

from companion.errors import UsageError

# The on-board install is the daemon for ArduPilot, `doctor`, `check` and `schema`; these extras add the rest.
EXTRAS = {
    "plot": ("matplotlib", "tqdm"),  # plan and sim: plots and progress bars
    "report": ("matplotlib", "tqdm", "scipy"),  # report and compare: the plots and the predictability measures
    "px4": ("mavsdk",),  # the PX4 link, for run and sim
}


def require(extra: str, needed_by: str) -> None:
    """UsageError naming `extra` when any of its modules is not installed."""
    missing = [name for name in EXTRAS[extra] if importlib.util.find_spec(name) is None]
    if missing:
        raise UsageError(f"{needed_by} needs the [{extra}] extra ({', '.join(missing)} not installed): "
                         f"pip install \"chaos-patrol[{extra}]\"")
