"""Run directories: one of its own for every start, whatever the board's clock says."""

import multiprocessing
import subprocess
import sys
import time

from companion.runtime.run_dirs import COUNTER_FILE, claim_run_dir, latest_run, run_number, runs

NOON = time.struct_time((2025, 6, 1, 12, 0, 0, 6, 152, 0))
BOOT_WITHOUT_RTC = time.struct_time((1970, 1, 1, 0, 0, 5, 3, 1, 0))  # a board that booted without a clock


def at(moment):
    return lambda: moment


def test_two_starts_in_the_same_second_get_two_directories(tmp_path):
    first = claim_run_dir(tmp_path, at(NOON))
    (first / "track.csv").write_text("the first run's log")
    second = claim_run_dir(tmp_path, at(NOON))
    assert (first.name, second.name) == ("run-000001-20250601-120000", "run-000002-20250601-120000")
    assert (first / "track.csv").read_text() == "the first run's log"
    assert list(second.iterdir()) == []
    assert latest_run(tmp_path) == second


def test_a_clock_set_back_still_orders_the_runs_by_number(tmp_path):
    before = claim_run_dir(tmp_path, at(NOON))
    after = claim_run_dir(tmp_path, at(BOOT_WITHOUT_RTC))
    assert after.name == "run-000002-19700101-000005"
    assert after.name.split("-", 2)[2] < before.name.split("-", 2)[2]  # by its time this run came first ...
    assert runs(tmp_path) == [before, after]  # ... but it is the later one
    assert latest_run(tmp_path) == after


def test_numbers_are_never_reused_after_runs_are_deleted(tmp_path):
    for _ in range(3):
        claim_run_dir(tmp_path, at(NOON)).rmdir()
    assert run_number(claim_run_dir(tmp_path, at(NOON))) == 4


def test_a_lost_or_damaged_counter_is_overtaken_by_the_directories_on_disk(tmp_path):
    for _ in range(3):
        claim_run_dir(tmp_path, at(NOON))
    (tmp_path / COUNTER_FILE).write_text("garbage")
    assert run_number(claim_run_dir(tmp_path, at(NOON))) == 4
    (tmp_path / COUNTER_FILE).unlink()
    assert run_number(claim_run_dir(tmp_path, at(NOON))) == 5


def test_a_directory_already_holding_the_next_name_is_left_alone(tmp_path):
    squatter = tmp_path / "run-000001-20250601-120000"
    squatter.mkdir()
    (squatter / "track.csv").write_text("someone else's")
    (tmp_path / COUNTER_FILE).write_text("0")
    claimed = claim_run_dir(tmp_path, at(NOON))
    assert claimed.name == "run-000002-20250601-120000"
    assert (squatter / "track.csv").read_text() == "someone else's"


def test_names_from_before_the_counter_and_other_files_are_not_runs(tmp_path):
    (tmp_path / "run-20250601-120000").mkdir()  # the clock-only name of earlier versions
    (tmp_path / "pilot-latch.json").write_text("{}")
    claimed = claim_run_dir(tmp_path, at(NOON))
    assert run_number(claimed) == 1
    assert runs(tmp_path) == [claimed]


def _claim_after(barrier, log_dir, out):
    barrier.wait()
    out.put(claim_run_dir(log_dir, at(NOON)).name)


def test_daemons_starting_together_take_turns(tmp_path):
    starts = 8
    context = multiprocessing.get_context("fork")
    barrier, out = context.Barrier(starts), context.Queue()
    processes = [context.Process(target=_claim_after, args=(barrier, tmp_path, out)) for _ in range(starts)]
    for p in processes:
        p.start()
    names = sorted(out.get(timeout=30) for _ in processes)
    for p in processes:
        p.join(30)
    assert names == [f"run-{n:06d}-20250601-120000" for n in range(1, starts + 1)]


def test_run_says_in_one_line_when_its_log_directory_cannot_be_written(tmp_path):
    blocked = tmp_path / "a-file"
    blocked.write_text("")
    mission = tmp_path / "mission.toml"
    mission.write_text(open("config/single-poi.toml").read() + f'\n[vehicle]\nlog_dir = "{blocked}"\n')
    # A process of its own: `run` sets up its log lines on stderr before it makes the run directory.
    done = subprocess.run([sys.executable, "-m", "companion.cli", "run", str(mission), "--connect",
                           "udpin:127.0.0.1:0"], capture_output=True, text=True, timeout=60)
    err = done.stderr.strip().splitlines()
    assert done.returncode == 2 and len(err) == 1, done.stderr
    assert "vehicle.log_dir" in err[0] and str(blocked) in err[0]
