"""Errors a user can fix, each rendered as one line that names the file, the key and the rule."""

from __future__ import annotations


class MissionError(Exception):
    """A mission file breaks a rule: `path: key: rule`."""

    def __init__(self, path: str, key: str, rule: str):
        self.path = path
        self.key = key
        self.rule = rule
        super().__init__(f"{path}: {key}: {rule}")
