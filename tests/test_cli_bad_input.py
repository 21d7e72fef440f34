"""Every bad input, generated: invalid mission files and invalid command lines each end in exactly one line on
stderr and exit code 2, with nothing written."""

import contextlib
import io
import re
import tempfile
from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from companion.cli import main

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = sorted((ROOT / "config").glob("*.toml"))
VALID = str(ROOT / "config" / "fig9-two-pois.toml")
ASSIGNMENT = re.compile(r"^(\s*[A-Za-z_]+\s*=\s*)(.+)$")
# Values no key of the mission format accepts: a table, and the non-finite floats TOML allows.
WRONG_VALUES = ("{ zz = 1 }", "nan", "inf", "-inf")
BOUNDED = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def run_cli(argv: list[str]) -> tuple[int, str]:
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = main(argv)
    return code, err.getvalue()


def assert_one_line_exit_2(code: int, err: str) -> None:
    assert code == 2, err
    assert err.endswith("\n") and err.count("\n") == 1, err
    assert "Traceback" not in err and err.startswith("chaos-patrol"), err


def command_line(command: str, mission: str, out: Path) -> list[str]:
    extra = {"check": [], "plan": ["--duration", "10", "--out", str(out)],
             "sim": ["--duration", "10", "--out", str(out)], "run": []}[command]
    return [command, mission] + extra


@st.composite
def invalid_missions(draw) -> bytes:
    text = draw(st.sampled_from(EXAMPLES)).read_text()
    lines = text.splitlines()
    assignments = [i for i, line in enumerate(lines) if ASSIGNMENT.match(line) and not line.lstrip().startswith("#")]
    how = draw(st.sampled_from(("wrong value", "unknown key", "missing name", "not text", "not toml")))
    if how == "wrong value":
        i = draw(st.sampled_from(assignments))
        lines[i] = ASSIGNMENT.sub(lambda m: m.group(1) + draw(st.sampled_from(WRONG_VALUES)), lines[i])
    elif how == "unknown key":
        sections = [i for i, line in enumerate(lines) if line.startswith("[")]
        lines.insert(draw(st.sampled_from(sections)) + 1, "zz_unknown = 1")
    elif how == "missing name":
        lines = [line for line in lines if not line.startswith("name =")]
    elif how == "not toml":
        lines.insert(draw(st.integers(0, len(lines))), draw(st.sampled_from(("[mission", "= 3", "a = ", "[[poi]"))))
    data = ("\n".join(lines) + "\n").encode()
    if how == "not text":
        data = draw(st.binary(min_size=1, max_size=64)).join([b"\xff\xfe", data[:40]])
    return data


@BOUNDED
@given(data=invalid_missions(), command=st.sampled_from(("check", "plan", "sim", "run")))
def test_an_invalid_mission_file_is_one_line_and_exit_2(data, command):
    with tempfile.TemporaryDirectory() as tmp:
        mission = Path(tmp) / "mission.toml"
        mission.write_bytes(data)
        out = Path(tmp) / "out"
        assert_one_line_exit_2(*run_cli(command_line(command, str(mission), out)))
        assert not out.exists()


bad_numbers = st.one_of(st.sampled_from(["nan", "inf", "-inf", "abc", "", "1e999", "0"]),
                        st.floats(max_value=0.0, allow_nan=False).map(repr))
bad_seeds = st.one_of(st.integers(max_value=-1).map(str), st.sampled_from(["x", "1.5", "nan", str(2**63)]))
bad_speedups = st.one_of(bad_numbers, st.floats(min_value=1001.0, allow_infinity=False).map(repr))


@st.composite
def invalid_command_lines(draw, out: Path, a_file: Path) -> list[str]:
    command = draw(st.sampled_from(("plan", "sim")))
    args = {"--duration": "10", "--out": str(out)}
    fault = draw(st.sampled_from(("duration", "seed", "speedup", "out is a file", "out under a file", "unknown",
                                  "missing duration", "no mission")))
    if fault == "duration":
        args["--duration"] = draw(bad_numbers)
    elif fault == "seed" and command == "plan":
        args["--seed"] = draw(bad_seeds)
    elif fault == "speedup" and command == "sim":
        args["--speedup"] = draw(bad_speedups)
    elif fault == "out is a file":
        args["--out"] = str(a_file)
    elif fault == "out under a file":
        args["--out"] = str(a_file / "sub")
    elif fault == "missing duration":
        del args["--duration"]
    elif fault != "no mission":  # an unknown option, or --seed / --speedup given to the command without it
        args["--bogus"] = "1"
    argv = [command] + ([] if fault == "no mission" else [VALID])
    for key, value in args.items():
        argv += [f"{key}={value}"]  # `=` keeps a value such as -1 from reading as an option
    return argv


@BOUNDED
@given(data=st.data())
def test_an_invalid_command_line_is_one_line_and_exit_2(data):
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "out"
        a_file = Path(tmp) / "a-file"
        a_file.write_text("not a directory\n")
        argv = data.draw(invalid_command_lines(out, a_file))
        assert_one_line_exit_2(*run_cli(argv))
        assert not out.exists()
        assert a_file.read_text() == "not a directory\n"
