"""The yard the rover learns, in lockstep against the mock ArduPilot rover: a second run of the same mission
into the same log directory starts with what the first learned, and forgets it once the obstacle is carried
away; an unreadable file is one line."""

import math

import shapely

from companion.learned_yard import shapes
from companion.runtime.learned_store import LearnedStore
from sitl_tests.daemon_harness import LockstepRun, events, read_track
from sitl_tests.obstacle_worlds import MIDPOINT_EAST_M, run_world, write_mission

POST = (MIDPOINT_EAST_M, 0.0)  # the post world's post, in mission coordinates


def test_a_second_run_of_the_mission_starts_with_what_the_first_learned(tmp_path):
    # The post on the A-B line is met on most passes between the two POIs: learned within two minutes.
    first = run_world("post", "skid", "obstacle_distance", seed=1, duration_s=150.0, out=tmp_path)
    assert first.contacts == 0
    learned_events = events(read_track(tmp_path / "track.csv"), "learned:")
    assert learned_events, "nothing learned in 150 s of passes by the post"
    run = LockstepRun(tmp_path / "mission.toml", tmp_path, frame="skid")
    cells = run.daemon.patrol.learned.learned_cells
    assert cells, "the second run starts with nothing learned"
    assert any(outline.distance(shapely.Point(POST)) < 0.5 for outline in shapes(cells))
    run.run(1.0)  # the first tick gives the planner the learned obstacles
    zones = run.daemon.patrol.learned_keep_outs
    assert zones and all(z.learned for z in zones)
    assert any(math.dist(POST, z.shape.centroid.coords[0]) < 1.0 for z in zones)
    # The post is carried away: the beams see the ground free where it stood, and the rover forgets it.
    run.rover.faults.replace_obstacles([])
    run.run(300.0, until=lambda: not run.daemon.patrol.learned.learned_cells)
    assert not run.daemon.patrol.learned.learned_cells, "the moved post is still learned after 300 s"
    summary = run.finish()
    assert summary["events"].get("learned", 0) >= 2  # "... learned in earlier runs, from ...", then forgotten
    assert run.learned_store.load(run.mission.frame) == (frozenset(), None)  # and so for the next run


def test_an_unreadable_learned_file_is_one_line_and_the_patrol_goes_on(tmp_path):
    mission = write_mission(tmp_path / "mission.toml", "post", 1, "obstacle_distance")
    store = LearnedStore(tmp_path, "world-post")
    store.path.write_text('{"version": 1, "cells_lat_lon": [[44.4', encoding="utf-8")  # torn by another tool
    run = LockstepRun(mission, tmp_path, frame="skid")
    run.run_until_state("patrolling", 30.0)
    run.finish()
    (line,) = events(read_track(tmp_path / "track.csv"), "learned_unreadable:")
    assert "not JSON" in line["event"] and "ignored, learning afresh" in line["event"]
