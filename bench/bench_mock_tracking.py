"""Tracking fidelity of the mock rover against real SITL: replays the setpoint paths of tracks that
`chaos-patrol run` recorded on real autopilots through the mock, in lockstep, and prints the cross-track
error (rover to the polyline of the setpoints sent) of both side by side.

Usage: python bench/bench_mock_tracking.py TRACE_DIR
TRACE_DIR holds the real tracks: ardupilot-ackermann-open.csv, px4-ackermann-open.csv (any of them).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from sitl_tests.tracking import cross_track_m, follow, patrol_runs, summary

TRACES = {"ardupilot-ackermann-open.csv": ("ardupilot", "ackermann"),
          "px4-ackermann-open.csv": ("px4", "ackermann")}


def main(trace_dir: Path) -> int:
    print(f"{'trace':32} {'rows':>5} {'real median':>12} {'real p95':>9} {'mock median':>12} {'mock p95':>9}")
    for name, (personality, frame) in TRACES.items():
        path = trace_dir / name
        if not path.exists():
            continue
        real, mock = [], []
        for setpoints, positions in patrol_runs(path):
            sp = setpoints.setpoints[:, 1:]
            real.append(cross_track_m(positions, sp))
            mock.append(cross_track_m(follow(setpoints, personality, frame), sp))
        real_all, mock_all = np.concatenate(real), np.concatenate(mock)
        print(f"{name:32} {len(real_all):5d} " + " ".join(f"{v:12.3f} {w:9.3f}" for v, w in
                                                         (summary(real_all), summary(mock_all))))
    return 0


if __name__ == "__main__":
    if len(sys.argv) != 2:
        print(__doc__, file=sys.stderr)
        sys.exit(2)
    sys.exit(main(Path(sys.argv[1])))
