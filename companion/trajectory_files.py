"""Writers for a planned trajectory: CSV rows at the setpoint rate and a GeoJSON of the path and POIs."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Sequence

import numpy as np

from companion.cells import Poi
from companion.config import Mission
from companion.decimal_text import fixed_point, formattable
from geo.enu import LocalFrame
from geo.fence import KeepOut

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


class PathPieces:
    """The path cut where the system or the cell changes, decimated for maps and plots."""

    def __init__(self):
        self._pieces: list[dict] = []  # each with "parts": its ENU points, an (n, 2) array a chunk

    @property
    def pieces(self) -> list[dict]:
        """One dict a piece: system, cell, a, b, t_start_s, t_end_s and enu, its (n, 2) ENU points."""
        out = []
        for piece in self._pieces:
            done = {k: v for k, v in piece.items() if k != "parts"}
            done["enu"] = np.concatenate(piece["parts"])
            out.append(done)
        return out

    def add(self, rows: dict[str, np.ndarray], names: dict[int, tuple[str, str]]) -> None:
        t = rows["t_s"]
        keep = np.flatnonzero(np.diff(np.floor(t / PATH_STEP_S), prepend=-1.0) > 0)
        if not keep.size:
            return
        systems, cells, t = rows["system"][keep], rows["cell"][keep], t[keep]
        enu = np.column_stack([rows["east_m"][keep], rows["north_m"][keep]])
        starts = np.flatnonzero(np.r_[True, (cells[1:] != cells[:-1]) | (systems[1:] != systems[:-1])]).tolist()
        for start, end in zip(starts, starts[1:] + [keep.size]):
            key = (systems[start], int(cells[start]))
            last = self._pieces[-1] if self._pieces else None
            if last is not None and last["key"] == key:
                last["parts"].append(enu[start:end])
            else:
                if last is not None:  # join the pieces so the drawn path has no holes
                    last["parts"].append(enu[start:start + 1])
                a, b = names[key[1]]
                last = {"key": key, "system": key[0], "cell": key[1], "a": a, "b": b,
                        "t_start_s": float(t[start]), "parts": [enu[start:end]]}
                self._pieces.append(last)
            last["t_end_s"] = float(t[end - 1])


def write_geojson(path: Path, mission: Mission, pieces: PathPieces, extra_pois: list[Poi],
                  learned: Sequence[KeepOut] = ()) -> None:
    """The path by system and cell, the POIs, the fence, the keep-outs and the learned obstacles (kind
    "learned")."""
    frame = LocalFrame(mission.origin)
    lines = [p for p in pieces.pieces if len(p["enu"]) >= 2]
    fence = mission.fence
    ring = list(fence.polygon_enu) + [fence.polygon_enu[0]] if fence and fence.fenced else []
    # One geodetic conversion for every vertex of every line and of the fence, split afterwards.
    enu = np.concatenate([p["enu"] for p in lines] + [np.array(ring, dtype=float).reshape(-1, 2)])
    lat, lon, _ = frame.to_geodetic(enu[:, 0], enu[:, 1])
    lat, lon = np.atleast_1d(lat), np.atleast_1d(lon)
    vertices = sum(len(p["enu"]) for p in lines)
    coordinates = _coordinate_lists(lon[:vertices], lat[:vertices], [len(p["enu"]) for p in lines])
    features = []
    for piece, text in zip(lines, coordinates):
        properties = {"system": piece["system"], "cell": piece["cell"], "a": piece["a"], "b": piece["b"],
                      "t_start_s": round(piece["t_start_s"], TIME_DECIMALS),
                      "t_end_s": round(piece["t_end_s"], TIME_DECIMALS),
                      "stroke": "#1f77b4" if piece["system"] == "lorenz" else "#ff7f0e"}
        features.append(f'{{"type": "Feature", "geometry": {{"type": "LineString", "coordinates": {text}}}, '
                        f'"properties": {json.dumps(properties)}}}')
    for poi in list(mission.pois) + extra_pois:
        point = [round(poi.lon_deg, GEOJSON_DECIMALS), round(poi.lat_deg, GEOJSON_DECIMALS)]
        features.append(json.dumps({"type": "Feature", "geometry": {"type": "Point", "coordinates": point},
                                    "properties": {"name": poi.name, "kind": "synthetic" if poi.synthetic else "real",
                                                   "east_m": round(poi.east_m, ENU_DECIMALS),
                                                   "north_m": round(poi.north_m, ENU_DECIMALS)}}))
    if ring:
        polygon = np.round(np.column_stack([lon[vertices:], lat[vertices:]]), GEOJSON_DECIMALS).tolist()
        features.append(json.dumps({"type": "Feature", "geometry": {"type": "Polygon", "coordinates": [polygon]},
                                    "properties": {"name": "fence", "margin_m": fence.margin_m,
                                                   "fill-opacity": 0.05}}))
    for zone in list(fence.keep_outs if fence else ()) + list(learned):
        features.append(json.dumps(_keep_out_feature(frame, zone)))
    path.write_text(f'{{"type": "FeatureCollection", "name": {json.dumps(mission.name)}, '
                    f'"features": [{", ".join(features)}]}}\n', encoding="utf-8")


def _keep_out_feature(frame: LocalFrame, zone: KeepOut) -> dict:
    """A keep-out as a GeoJSON polygon (a circle as its 64-edge polygon, with its centre and radius kept); a
    learned obstacle is kind "learned", drawn apart."""
    e, n = (np.asarray(c, dtype=float) for c in zone.shape.exterior.xy)
    lat, lon, _ = frame.to_geodetic(e, n)
    ring = np.round(np.column_stack([np.atleast_1d(lon), np.atleast_1d(lat)]), GEOJSON_DECIMALS).tolist()
    properties = {"name": zone.name, "kind": "learned" if zone.learned else "keep_out", "margin_m": zone.margin_m,
                  "fill": "#9467bd" if zone.learned else "#d62728", "fill-opacity": 0.35}
    if zone.circle_enu is not None:
        properties["radius_m"] = zone.circle_enu[2]
    return {"type": "Feature", "geometry": {"type": "Polygon", "coordinates": [ring]}, "properties": properties}


def _coordinate_lists(lon: np.ndarray, lat: np.ndarray, lengths: list[int]) -> list[str]:
    """The GeoJSON text of each line's [[lon, lat], ...], the lines' vertices one after the other."""
    if not (formattable(lon, GEOJSON_DECIMALS) and formattable(lat, GEOJSON_DECIMALS)):  # nan, inf
        lonlat = np.round(np.column_stack([lon, lat]), GEOJSON_DECIMALS).tolist()
        ends = np.cumsum(lengths).tolist()
        return [json.dumps(lonlat[end - n:end]) for n, end in zip(lengths, ends)]
    opening = np.full((lon.size, 1), ord("["), dtype=np.uint8)
    rows = np.hstack([opening] + fixed_point(lon, GEOJSON_DECIMALS, b", ") + fixed_point(lat, GEOJSON_DECIMALS, b"], "))
    text = rows.tobytes().translate(None, b"\0").decode()
    offsets = np.r_[0, np.cumsum(np.count_nonzero(rows, axis=1))].tolist()
    starts = np.r_[0, np.cumsum(lengths)].tolist()
    return [f"[{text[offsets[a]:offsets[b] - 2]}]" for a, b in zip(starts, starts[1:])]
