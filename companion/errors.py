"""Errors a user can fix, each rendered as one line that names the file, the key and the rule."""

from __future__ import annotations


class MissionError(Exception):
    """A mission file breaks a rule: `path: key: rule`, or `path: rule` when the whole file is at fault."""

    def __init__(self, path: str, key: str | None, rule: str):
        self.path = path
        self.key = key
        self.rule = rule
        super().__init__(f"{path}: {key}: {rule}" if key else f"{path}: {rule}")


class UsageError(Exception):
    """A command line that cannot work, found after parsing (an output directory that cannot be made)."""
