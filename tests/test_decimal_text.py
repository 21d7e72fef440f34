import numpy as np

from companion.decimal_text import fixed_point, formattable
from companion.trajectory_files import _csv_lines


def as_text(blocks):
    return [bytes(row[row != 0]).decode() for row in np.hstack(blocks)]


def test_fixed_point_writes_what_percent_formatting_writes():
    rng = np.random.default_rng(4)
    values = rng.normal(size=20000) * 10.0 ** rng.integers(-6, 7, 20000)
    edges = [0.0, -0.0, 0.5, 0.25, 0.125, 2.5, -2.5, 1e-9, -1e-9, 9.95, -9.95, 99.99995, 44.426800005, 86400.0]
    for decimals in (1, 3, 4, 5, 8):
        # Halves of the last digit, where rounding the scaled product alone would go wrong.
        near_ties = np.round(values, decimals) + 0.5 * 10.0 ** -decimals
        column = np.concatenate([values, edges, near_ties])
        assert as_text(fixed_point(column, decimals)) == [f"{v:.{decimals}f}" for v in column]
        assert as_text(fixed_point(column, decimals, b",")) == [f"{v:.{decimals}f}," for v in column]


def test_what_fixed_point_cannot_take_is_said():
    assert formattable(np.array([1.5, -3e6]), 8)
    assert not formattable(np.array([1.5, np.nan]), 4)
    assert not formattable(np.array([np.inf]), 1)
    assert not formattable(np.array([1e12]), 8)  # 1e20 after scaling: past exact integers


def chunk(zhat):
    n = len(zhat)
    columns = {name: np.linspace(-2.0, 3.0, n) for name in ("t_s", "lat", "lon", "east_m", "north_m", "tau",
                                                            "xhat", "yhat")}
    columns["zhat"] = np.asarray(zhat, dtype=float)
    columns["labels"] = np.array([b"0,POI1,POI2,lorenz,"] * n)
    return columns


def test_csv_lines_match_percent_formatting_also_where_the_byte_matrix_cannot_go():
    for zhat in ([27.0, -0.00004, 31.25], [27.0, np.nan, np.inf]):
        lines = _csv_lines(chunk(zhat)).decode().splitlines()
        c = chunk(zhat)
        expected = [f"{c['t_s'][i]:.1f},{c['lat'][i]:.8f},{c['lon'][i]:.8f},{c['east_m'][i]:.3f},"
                    f"{c['north_m'][i]:.3f},0,POI1,POI2,lorenz,{c['tau'][i]:.5f},{c['xhat'][i]:.4f},"
                    f"{c['yhat'][i]:.4f},{c['zhat'][i]:.4f}" for i in range(len(zhat))]
        assert lines == expected
