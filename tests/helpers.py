"""Small mission builders shared by the unit tests."""

from __future__ import annotations

from companion.config import Mission, parse_mission


def two_poi_mission(**sections) -> Mission:
    doc = {"mission": {"name": "t", "speed_m_s": 1.0, "origin": {"lat": 44.0, "lon": 26.0}},
           "poi": [{"name": "A", "east_m": -5.0, "north_m": 0.0}, {"name": "B", "east_m": 5.0, "north_m": 0.0}]}
    for key, value in sections.items():
        if key in doc and isinstance(doc[key], dict):
            doc[key] = doc[key] | value
        else:
            doc[key] = value
    return parse_mission(doc)


def five_poi_mission(kind: str = "ring", schedule: dict | None = None, **sections) -> Mission:
    """Figure 10's POIs; `schedule` adds keys to [schedule] beside the kind."""
    pois = [("POI1", -5.0, 0.0), ("POI2", 5.0, 0.0), ("POI3", 5.0, 10.0), ("POI4", 12.5, 17.5), ("POI5", 18.5, 12.5)]
    return two_poi_mission(poi=[{"name": n, "east_m": e, "north_m": nn} for n, e, nn in pois],
                           schedule={"kind": kind} | (schedule or {}), **sections)
