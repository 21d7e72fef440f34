"""A command whose extra is not installed says which one in one line and exits 2, before doing anything;
the on-board commands need none. A missing module is simulated as Python's import system sees one that is
blocked: sys.modules[name] = None."""

import sys

import pytest

from companion.extras import EXTRAS
from test_cli_bad_input import assert_one_line_exit_2, run_cli

FIG12 = "config/fig12-obstacles.toml"
EVERY_EXTRA_MODULE = sorted({name for names in EXTRAS.values() for name in names})


def command_lines(out):
    return {
        "plan": ["plan", FIG12, "--duration", "10", "--out", str(out)],
        "sim": ["sim", FIG12, "--duration", "10", "--out", str(out)],
        "sim-px4": ["sim", FIG12, "--duration", "10", "--personality", "px4", "--realtime", "--out", str(out)],
        "report": ["report", "track.csv", "--mission", FIG12, "--out", str(out)],
        "compare": ["compare", FIG12, "--duration", "10", "--out", str(out)],
        "run-px4": ["run", FIG12, "--autopilot", "px4", "--connect", "udpin://127.0.0.1:14540"],
    }


@pytest.mark.parametrize("command, missing, extra", [
    ("plan", "matplotlib", "plot"), ("sim", "tqdm", "plot"), ("report", "scipy", "report"),
    ("compare", "matplotlib", "report"), ("sim-px4", "mavsdk", "px4"), ("run-px4", "mavsdk", "px4"),
])
def test_a_missing_extra_is_named_in_one_line(tmp_path, monkeypatch, command, missing, extra):
    monkeypatch.setitem(sys.modules, missing, None)
    out = tmp_path / "out"
    code, err = run_cli(command_lines(out)[command])
    assert_one_line_exit_2(code, err)
    assert f"needs the [{extra}] extra ({missing} not installed)" in err
    assert f'pip install "chaos-patrol[{extra}]"' in err
    assert not out.exists()


def test_check_and_schema_need_no_extra(monkeypatch, tmp_path):
    for name in EVERY_EXTRA_MODULE:
        monkeypatch.setitem(sys.modules, name, None)
    assert run_cli(["check", FIG12])[0] == 0
    assert run_cli(["schema", "--out", str(tmp_path / "schema.json")])[0] == 0
