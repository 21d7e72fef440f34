"""Writers for a planned trajectory: CSV rows at the setpoint rate and a GeoJSON of the path and POIs."""

from __future__ import annotations

import itertools
import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from companion.cells import Poi
from companion.config import Mission
from geo.enu import LocalFrame

CSV_COLUMNS = ("t_s", "lat", "lon", "east_m", "north_m", "cell", "a", "b", "system", "tau", "xhat", "yhat",
               "zhat")
# One %-format for a whole chunk of rows: a single C-level formatting call instead of one f-string a row.
# The labels (cell, a, b, system) come in already joined, since they repeat.
_ROW_FORMAT = "%.1f,%.8f,%.8f,%.3f,%.3f,%s,%.5f,%.4f,%.4f,%.4f\n"
# The map and the plot keep two points a second: at walking speed that is the spacing of the planner's own
# knots (0.5 m of path), so the curves lose nothing the Hermite dense output adds, at a fifth of the CSV's rows.
PATH_STEP_S = 0.5
GEOJSON_DECIMALS = 7  # degrees: about 1 cm, finer than any GNSS fix
ENU_DECIMALS = 3  # metres: 1 mm
TIME_DECIMALS = 1  # seconds: the setpoint period


class TrajectoryCsv:
    """trajectory.csv, written beside under a temporary name and moved into place only when complete, so a
    failed or interrupted plan never leaves a half-written file behind."""

    def __init__(self, path: Path):
        self._path = path
        self._partial = path.with_name(path.name + ".partial")
        self._fh = open(self._partial, "w", encoding="utf-8", newline="")
        self._fh.write(",".join(CSV_COLUMNS) + "\n")

    def write(self, rows: dict[str, np.ndarray], lat: np.ndarray, lon: np.ndarray,
              names: dict[int, tuple[str, str]]) -> None:
        """rows from Planner.sample; names: cell index -> (a, b) POI names for every cell in rows."""
        cells, systems = rows["cell"], rows["system"]
        # The labels change only where the cell or the system does: one string per run of rows.
        starts = np.flatnonzero(np.r_[True, (cells[1:] != cells[:-1]) | (systems[1:] != systems[:-1])])
        label_column: list[str] = []
        for start, end in zip(starts.tolist(), starts[1:].tolist() + [cells.size]):
            cell = int(cells[start])
            label_column += [f"{cell},{names[cell][0]},{names[cell][1]},{systems[start]}"] * (end - start)
        columns = (rows["t_s"].tolist(), lat.tolist(), lon.tolist(), rows["east_m"].tolist(),
                   rows["north_m"].tolist(), label_column, rows["tau"].tolist(), rows["xhat"].tolist(),
                   rows["yhat"].tolist(), rows["zhat"].tolist())
        self._fh.write((_ROW_FORMAT * len(label_column)) % tuple(itertools.chain.from_iterable(zip(*columns))))

    def close(self, complete: bool = True) -> None:
        self._fh.close()
        if complete:
            os.replace(self._partial, self._path)
        else:
            self._partial.unlink(missing_ok=True)

    def __enter__(self) -> "TrajectoryCsv":
        return self

    def __exit__(self, exc_type, *exc) -> None:
        self.close(complete=exc_type is None)


@dataclass
class PathPieces:
    """The path cut where the system or the cell changes, decimated for maps and plots."""

    pieces: list[dict] = field(default_factory=list)

    def add(self, rows: dict[str, np.ndarray], names: dict[int, tuple[str, str]]) -> None:
        t = rows["t_s"]
        keep = np.flatnonzero(np.diff(np.floor(t / PATH_STEP_S), prepend=-1.0) > 0)
        systems, cells = rows["system"][keep].tolist(), rows["cell"][keep].tolist()
        east, north, times = rows["east_m"][keep].tolist(), rows["north_m"][keep].tolist(), t[keep].tolist()
        for system, cell, e, n, t_s in zip(systems, cells, east, north, times):
            key = (system, cell)
            point = (e, n)
            if self.pieces and self.pieces[-1]["key"] == key:
                self.pieces[-1]["enu"].append(point)
                self.pieces[-1]["t_end_s"] = t_s
            else:
                if self.pieces:  # join the pieces so the drawn path has no holes
                    self.pieces[-1]["enu"].append(point)
                a, b = names[cell]
                self.pieces.append({"key": key, "system": system, "cell": cell, "a": a, "b": b,
                                    "t_start_s": t_s, "t_end_s": t_s, "enu": [point]})


def write_geojson(path: Path, mission: Mission, pieces: PathPieces, extra_pois: list[Poi]) -> None:
    frame = LocalFrame(mission.origin)
    lines = [p for p in pieces.pieces if len(p["enu"]) >= 2]
    ring = list(mission.fence.polygon_enu) + [mission.fence.polygon_enu[0]] if mission.fence else []
    # One geodetic conversion for every vertex of every line and of the fence, split afterwards.
    points = [pt for p in lines for pt in p["enu"]] + ring
    enu = np.array(points, dtype=float).reshape(-1, 2)
    lat, lon, _ = frame.to_geodetic(enu[:, 0], enu[:, 1])
    lonlat = np.round(np.column_stack([np.atleast_1d(lon), np.atleast_1d(lat)]), GEOJSON_DECIMALS).tolist()
    features = []
    start = 0
    for piece in lines:
        end = start + len(piece["enu"])
        properties = {"system": piece["system"], "cell": piece["cell"], "a": piece["a"], "b": piece["b"],
                      "t_start_s": round(piece["t_start_s"], TIME_DECIMALS),
                      "t_end_s": round(piece["t_end_s"], TIME_DECIMALS),
                      "stroke": "#1f77b4" if piece["system"] == "lorenz" else "#ff7f0e"}
        features.append({"type": "Feature", "geometry": {"type": "LineString", "coordinates": lonlat[start:end]},
                         "properties": properties})
        start = end
    for poi in list(mission.pois) + extra_pois:
        coordinates = [round(poi.lon_deg, GEOJSON_DECIMALS), round(poi.lat_deg, GEOJSON_DECIMALS)]
        features.append({"type": "Feature", "geometry": {"type": "Point", "coordinates": coordinates},
                         "properties": {"name": poi.name, "kind": "synthetic" if poi.synthetic else "real",
                                        "east_m": round(poi.east_m, ENU_DECIMALS),
                                        "north_m": round(poi.north_m, ENU_DECIMALS)}})
    if mission.fence:
        features.append({"type": "Feature", "geometry": {"type": "Polygon", "coordinates": [lonlat[start:]]},
                         "properties": {"name": "fence", "margin_m": mission.fence.margin_m, "fill-opacity": 0.05}})
    doc = {"type": "FeatureCollection", "name": mission.name, "features": features}
    path.write_text(json.dumps(doc) + "\n", encoding="utf-8")
