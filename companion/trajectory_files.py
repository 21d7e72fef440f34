"""Writers for a planned trajectory: CSV rows at the setpoint rate and a GeoJSON of the path and POIs."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from companion.config import Mission, Poi
from geo.enu import LocalFrame

CSV_COLUMNS = ("t_s", "lat", "lon", "east_m", "north_m", "cell", "a", "b", "system", "tau", "xhat", "yhat",
               "zhat")
PATH_STEP_S = 0.2  # the map and plot keep five points a second: smooth curves at walking speed, far smaller than the CSV


class TrajectoryCsv:
    def __init__(self, path: Path):
        self._fh = open(path, "w", encoding="utf-8", newline="")
        self._fh.write(",".join(CSV_COLUMNS) + "\n")

    def write(self, rows: dict[str, np.ndarray], lat: np.ndarray, lon: np.ndarray, a: np.ndarray,
              b: np.ndarray) -> None:
        lines = [
            f"{t:.1f},{la:.8f},{lo:.8f},{e:.3f},{n:.3f},{c},{an},{bn},{s},{tau:.5f},{x:.4f},{y:.4f},{z:.4f}\n"
            for t, la, lo, e, n, c, an, bn, s, tau, x, y, z in zip(
                rows["t_s"], lat, lon, rows["east_m"], rows["north_m"], rows["cell"], a, b, rows["system"],
                rows["tau"], rows["xhat"], rows["yhat"], rows["zhat"])
        ]
        self._fh.writelines(lines)

    def close(self) -> None:
        self._fh.close()


@dataclass
class PathPieces:
    """The path cut where the system or the cell changes, decimated for maps and plots."""

    pieces: list[dict] = field(default_factory=list)

    def add(self, rows: dict[str, np.ndarray], a: np.ndarray, b: np.ndarray) -> None:
        t = rows["t_s"]
        keep = np.flatnonzero(np.diff(np.floor(t / PATH_STEP_S), prepend=-1.0) > 0)
        systems, cells = rows["system"], rows["cell"]
        for i in keep:
            key = (systems[i], int(cells[i]))
            point = (float(rows["east_m"][i]), float(rows["north_m"][i]))
            if self.pieces and self.pieces[-1]["key"] == key:
                self.pieces[-1]["enu"].append(point)
                self.pieces[-1]["t_end_s"] = float(t[i])
            else:
                if self.pieces:  # join the pieces so the drawn path has no holes
                    self.pieces[-1]["enu"].append(point)
                self.pieces.append({"key": key, "system": systems[i], "cell": int(cells[i]), "a": str(a[i]),
                                    "b": str(b[i]), "t_start_s": float(t[i]), "t_end_s": float(t[i]),
                                    "enu": [point]})


def write_geojson(path: Path, mission: Mission, pieces: PathPieces, extra_pois: list[Poi]) -> None:
    frame = LocalFrame(mission.origin)

    def lonlat(points):
        e = np.array([p[0] for p in points])
        n = np.array([p[1] for p in points])
        lat, lon, _ = frame.to_geodetic(e, n)
        return [[round(float(x), 8), round(float(y), 8)] for x, y in zip(np.atleast_1d(lon), np.atleast_1d(lat))]

    features = []
    for piece in pieces.pieces:
        if len(piece["enu"]) < 2:
            continue
        features.append({"type": "Feature", "geometry": {"type": "LineString", "coordinates": lonlat(piece["enu"])},
                         "properties": {k: piece[k] for k in ("system", "cell", "a", "b", "t_start_s", "t_end_s")}
                         | {"stroke": "#1f77b4" if piece["system"] == "lorenz" else "#ff7f0e"}})
    for poi in list(mission.pois) + extra_pois:
        features.append({"type": "Feature",
                         "geometry": {"type": "Point", "coordinates": [round(poi.lon_deg, 8), round(poi.lat_deg, 8)]},
                         "properties": {"name": poi.name, "kind": "synthetic" if poi.synthetic else "real",
                                        "east_m": round(poi.east_m, 3), "north_m": round(poi.north_m, 3)}})
    if mission.fence:
        ring = list(mission.fence.polygon_enu) + [mission.fence.polygon_enu[0]]
        features.append({"type": "Feature", "geometry": {"type": "Polygon", "coordinates": [lonlat(ring)]},
                         "properties": {"name": "fence", "margin_m": mission.fence.margin_m, "fill-opacity": 0.05}})
    doc = {"type": "FeatureCollection", "name": mission.name, "features": features}
    path.write_text(json.dumps(doc) + "\n", encoding="utf-8")
