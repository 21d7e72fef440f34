"""TOML text of a mission document (a dict as tomllib reads one), for a mission written rather than typed.

Tables become sections, lists of tables arrays of tables, a table inside a section or a list an inline
table; strings are basic strings (JSON's escapes are TOML's), floats keep every digit (repr)."""

from __future__ import annotations

import json
from typing import Any


def value_text(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)
    if isinstance(value, dict):
        return "{ " + ", ".join(f"{_key(k)} = {value_text(v)}" for k, v in value.items()) + " }"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(value_text(v) for v in value) + "]"
    raise TypeError(f"no TOML for {type(value).__name__}")


def _key(key: str) -> str:
    return key if key.replace("_", "").replace("-", "").isalnum() else json.dumps(key)


def _table_array(value: Any) -> bool:
    return isinstance(value, list) and bool(value) and all(isinstance(v, dict) for v in value)


def document_text(document: dict[str, Any], header: str = "") -> str:
    """The document as TOML text; `header` lines become comments at the top."""
    lines = [f"# {line}" for line in header.splitlines()]
    lines += [f"{_key(k)} = {value_text(v)}" for k, v in document.items()
              if not isinstance(v, dict) and not _table_array(v)]
    for name, value in document.items():
        if isinstance(value, dict):
            lines += ["", f"[{_key(name)}]"] + [f"{_key(k)} = {value_text(v)}" for k, v in value.items()]
        elif _table_array(value):
            for entry in value:
                lines += ["", f"[[{_key(name)}]]"] + [f"{_key(k)} = {value_text(v)}" for k, v in entry.items()]
    return "\n".join(lines) + "\n"
