"""Writers for a planned trajectory: CSV rows at the setpoint rate and a GeoJSON of the path and POIs."""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from companion.config import Mission, Poi
from companion.decimal_text import fixed_point, formattable
from geo.enu import LocalFrame

CSV_COLUMNS = ("t_s", "lat", "lon", "east_m", "north_m", "cell", "a", "b", "system", "tau", "xhat", "yhat",
               "zhat")
# Decimals of each numeric column; the labels (cell, a, b, system) sit between north_m and tau, one string.
_BEFORE_LABELS = (("t_s", 1), ("lat", 8), ("lon", 8), ("east_m", 3), ("north_m", 3))
_AFTER_LABELS = (("tau", 5), ("xhat", 4), ("yhat", 4), ("zhat", 4))
# Rows gathered before they are formatted together: numpy's per-call cost is spread over many rows.
_ROWS_PER_WRITE = 8192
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
        self._fh = open(self._partial, "wb")
        self._fh.write((",".join(CSV_COLUMNS) + "\n").encode())
        self._pending: list[dict[str, np.ndarray]] = []
        self._pending_rows = 0

    def write(self, rows: dict[str, np.ndarray], lat: np.ndarray, lon: np.ndarray,
              names: dict[int, tuple[str, str]]) -> None:
        """rows from Planner.sample; names: cell index -> (a, b) POI names for every cell in rows."""
        cells, systems = rows["cell"], rows["system"]
        # The labels change only where the cell or the system does: one string per run of rows.
        starts = np.flatnonzero(np.r_[True, (cells[1:] != cells[:-1]) | (systems[1:] != systems[:-1])])
        labels = [f"{int(cells[i])},{names[int(cells[i])][0]},{names[int(cells[i])][1]},{systems[i]},".encode()
                  for i in starts.tolist()]
        columns = {name: np.asarray(rows[name], dtype=float) for name in ("t_s", "east_m", "north_m", "tau",
                                                                           "xhat", "yhat", "zhat")}
        columns.update(lat=np.asarray(lat, dtype=float), lon=np.asarray(lon, dtype=float),
                       labels=np.repeat(np.array(labels), np.diff(np.r_[starts, cells.size])))
        self._pending.append(columns)
        self._pending_rows += cells.size
        if self._pending_rows >= _ROWS_PER_WRITE:
            self._flush()

    def _flush(self) -> None:
        if not self._pending:
            return
        chunk = {name: np.concatenate([p[name] for p in self._pending]) for name in self._pending[0]}
        self._pending, self._pending_rows = [], 0
        self._fh.write(_csv_lines(chunk))

    def close(self, complete: bool = True) -> None:
        try:
            if complete:
                self._flush()
        finally:
            self._fh.close()
        if complete:
            os.replace(self._partial, self._path)
        else:
            self._partial.unlink(missing_ok=True)

    def __enter__(self) -> "TrajectoryCsv":
        return self

    def __exit__(self, exc_type, *exc) -> None:
        self.close(complete=exc_type is None)


def _csv_lines(chunk: dict[str, np.ndarray]) -> bytes:
    """The CSV lines of a chunk of rows, as %.Nf would write each number."""
    labels = chunk["labels"]  # each with the comma after it
    label_bytes = labels.view(np.uint8).reshape(labels.size, labels.itemsize)
    if not (all(formattable(chunk[name], decimals) for name, decimals in _BEFORE_LABELS + _AFTER_LABELS)
            and not np.any((label_bytes[:, :-1] == 0) & (label_bytes[:, 1:] != 0))):
        # What the byte matrix cannot carry (nan, inf, a NUL in a name): this chunk is %-formatted instead.
        row = ",".join(f"%.{d}f" for _, d in _BEFORE_LABELS) + ",%s" + ",".join(f"%.{d}f" for _, d in _AFTER_LABELS)
        columns = [chunk[name].tolist() for name, _ in _BEFORE_LABELS] + [[b.decode() for b in labels.tolist()]]
        columns += [chunk[name].tolist() for name, _ in _AFTER_LABELS]
        return "".join(row % values + "\n" for values in zip(*columns)).encode()
    blocks = []
    for name, decimals in _BEFORE_LABELS:
        blocks += fixed_point(chunk[name], decimals, b",")
    blocks.append(label_bytes)
    for name, decimals in _AFTER_LABELS:
        blocks += fixed_point(chunk[name], decimals, b"\n" if name == _AFTER_LABELS[-1][0] else b",")
    return np.hstack(blocks).tobytes().translate(None, b"\0")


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
