"""`chaos-patrol schema [--out FILE]`: the JSON Schema of the mission format, for editors."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from companion.errors import UsageError


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "schema", help="print the JSON Schema of mission files, for editors (taplo, Even Better TOML)",
        description="Print the JSON Schema (draft-07) of mission files, made from the same key declarations "
                    "the loader checks, so that an editor with a TOML language server (taplo, Even Better TOML) "
                    "completes keys, shows what each means, and marks wrong types, values out of range and "
                    "unknown keys as you type. Point a mission file at it with a first line "
                    "`#:schema PATH/TO/mission.schema.json` (a path relative to the mission file). The rules "
                    "between keys (cells of known POIs, POIs inside the fence, eq. 2.8) only `check` applies.")
    p.add_argument("--out", metavar="FILE", help="write the schema to FILE instead of standard output")
    return p


def schema_text() -> str:
    from companion.mission_format import json_schema

    return json.dumps(json_schema(), indent=2) + "\n"


def run(args: argparse.Namespace) -> int:
    text = schema_text()
    if args.out is None:
        sys.stdout.write(text)
        return 0
    try:
        Path(args.out).write_text(text, encoding="utf-8")
    except OSError as exc:
        raise UsageError(f"schema: --out: cannot write {args.out}: {exc.strerror}") from None
    return 0
