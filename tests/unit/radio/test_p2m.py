"""Wireless InSite ``.p2m`` receiver-grid import: parsing, gridding, SINR, rescaling, errors."""

from __future__ import annotations

import math
from collections.abc import Iterable
from pathlib import Path

import numpy as np
import pytest

from uavoran.errors import UserError
from uavoran.radio.p2m import grid_from_points, import_p2m, import_p2m_command, read_p2m
from uavoran.radio.radiomap import RadioMap

POWER_HEADER = "#   Rx#      X(m)      Y(m)      Z(m)   Distance(m)   Power(dBm)   Phase(Deg)"
SINR_HEADER = "#   Rx#      X(m)      Y(m)      Z(m)   Distance(m)   SINR(dB)"


def db(mw: float) -> float:
    """mW -> dBm."""
    return 10.0 * math.log10(mw)


def mw(dbm: float) -> float:
    """dBm -> mW."""
    return 10.0 ** (dbm / 10.0)


def grid_points(nx: int, ny: int, dx: float = 5.0, x0: float = 100.0, y0: float = -50.0):
    """Receiver positions row by row (x fastest): list of (id, x, y)."""
    pts = []
    for iy in range(ny):
        for ix in range(nx):
            pts.append((iy * nx + ix + 1, x0 + ix * dx, y0 + iy * dx))
    return pts


def write_p2m(
    path: Path,
    rows: Iterable[tuple],
    *,
    header: list[str] | None = None,
    sci: bool = False,
    count: int | None = None,
) -> Path:
    """Write a .p2m file; ``rows`` are ``(id, x, y, z, distance, value[, phase])``."""
    lines = list(header if header is not None else ["# Receiver Set: Rx grid", POWER_HEADER])
    if count is not None:
        lines.append(str(count))
    for r in rows:
        nums = [f"{v:.6e}" if sci else f"{v:g}" for v in r[1:]]
        lines.append("  ".join([str(r[0]), *nums]))
    path.write_text("\n".join(lines) + "\n")
    return path


def power_rows(pts, power: dict[int, float] | float, z: float = 100.0, skip=()):
    """Power-file rows for the points; ``power`` per id (or one value); ids in skip omitted."""
    rows = []
    for rid, x, y in pts:
        if rid in skip:
            continue
        p = power[rid] if isinstance(power, dict) else power
        rows.append((rid, x, y, z, 123.4, p, 45.0))
    return rows


def sinr_rows(pts, sinr: dict[int, float], z: float = 100.0, skip=()):
    return [(rid, x, y, z, 10.0, sinr[rid]) for rid, x, y in pts if rid not in skip]


# ---------------------------------------------------------------------- parsing


@pytest.mark.parametrize("n_header", [0, 1, 3, 25])
def test_header_of_any_length(tmp_path: Path, n_header: int) -> None:
    header = [f"# line {i} " + "x" * (10 * i) for i in range(n_header)]
    pts = grid_points(3, 2)
    f = write_p2m(tmp_path / "a.p2m", power_rows(pts, -80.5), header=header)
    g = read_p2m(f)
    assert len(g) == 6 and g.kind == "power"
    assert np.allclose(g.values, -80.5)
    assert list(g.ids) == [1, 2, 3, 4, 5, 6]
    assert g.x_m[1] == 105.0 and g.y_m[3] == -45.0 and g.z_m[0] == 100.0
    assert len(g.header) == n_header


def test_plain_and_scientific_numbers_agree(tmp_path: Path) -> None:
    pts = grid_points(3, 3)
    power = {rid: -60.0 - 1.2345 * rid for rid, _, _ in pts}
    a = read_p2m(write_p2m(tmp_path / "plain.p2m", power_rows(pts, power)))
    b = read_p2m(write_p2m(tmp_path / "sci.p2m", power_rows(pts, power), sci=True))
    assert "e+02" in (tmp_path / "sci.p2m").read_text()
    for attr in ("x_m", "y_m", "z_m", "values"):
        assert np.allclose(getattr(a, attr), getattr(b, attr), rtol=1e-6)


def test_point_count_line(tmp_path: Path) -> None:
    pts = grid_points(2, 2)
    g = read_p2m(write_p2m(tmp_path / "c.p2m", power_rows(pts, -70.0), count=4))
    assert len(g) == 4
    f = write_p2m(tmp_path / "bad.p2m", power_rows(pts, -70.0), count=5)
    with pytest.raises(UserError, match=r"bad\.p2m:3: the header says 5 points .* 4"):
        read_p2m(f)


def test_no_path_flag_becomes_nan(tmp_path: Path) -> None:
    pts = grid_points(2, 2)
    f = write_p2m(tmp_path / "f.p2m", power_rows(pts, {1: -70.0, 2: -250.0, 3: -300, 4: -90}))
    g = read_p2m(f)
    assert np.array_equal(np.isnan(g.values), [False, True, True, False])
    assert list(g.valid) == [True, False, False, True]


def test_sinr_kind_detection(tmp_path: Path) -> None:
    pts = grid_points(2, 1)
    six = write_p2m(tmp_path / "six.p2m", sinr_rows(pts, {1: 3.0, 2: 4.0}), header=[])
    assert read_p2m(six).kind == "sinr"
    seven_rows = [(*r, 0.0) for r in sinr_rows(pts, {1: 3.0, 2: 4.0})]
    by_header = write_p2m(tmp_path / "h.p2m", seven_rows, header=["# SINR (dB) of Rx grid"])
    assert read_p2m(by_header).kind == "sinr"
    plain = write_p2m(tmp_path / "p.p2m", seven_rows, header=[POWER_HEADER])
    assert read_p2m(plain).kind == "power"
    with pytest.raises(UserError, match="header names a power column"):
        read_p2m(plain, kind="sinr")  # (a power file read as SINR: outage 1.000, silently)
    with pytest.raises(UserError, match="header names SINR"):
        read_p2m(by_header, kind="power")
    headless = write_p2m(tmp_path / "n.p2m", seven_rows, header=[])
    g = read_p2m(headless, kind="sinr")  # no header to disagree: the kind given is taken
    assert g.kind == "sinr" and list(g.values) == [3.0, 4.0]


# ---------------------------------------------------------------------- gridding


def test_grid_from_points_tolerates_noise_and_missing_lines() -> None:
    rng = np.random.default_rng(0)
    xs, ys = np.meshgrid(1000.0 + 5.0 * np.arange(6), 20.0 + 5.0 * np.arange(4))
    keep = np.ones(xs.shape, bool)
    keep[:, 2] = False  # a whole missing column
    keep[3, 4] = False  # a missing receiver
    v = np.arange(keep.sum(), dtype=float)
    for noise, tol in ((1e-5, None), (0.02, 0.05)):  # float noise; printing noise, given tol
        x = xs[keep] + rng.uniform(-noise, noise, keep.sum())
        y = ys[keep] + rng.uniform(-noise, noise, keep.sum())
        gp = grid_from_points(x, y, v, tol_m=tol)
        assert gp.values.shape == (4, 6)
        assert np.allclose(gp.spacing_m, (5.0, 5.0), atol=0.01)
        assert np.array_equal(np.isnan(gp.values), ~keep)
        assert np.array_equal(gp.values[keep], v)
        assert np.allclose(gp.x_m, xs[0], atol=0.05) and np.allclose(gp.y_m, ys[:, 0], atol=0.05)
    exact = grid_from_points(xs.ravel(), ys.ravel(), np.zeros(xs.size))
    assert exact.spacing_m == (5.0, 5.0) and exact.x_m[0] == 1000.0


def test_printing_noise_in_files_is_tolerated(tmp_path: Path) -> None:
    # six significant digits: 999.995 and 1000.00 are the same grid line
    text = "\n".join(
        [
            POWER_HEADER,
            "1 9.99995e+02 2.00000e+01 1.5e+00 1.0e+01 -7.0e+01 0.0e+00",
            "2 1.00500e+03 2.00000e+01 1.5e+00 1.0e+01 -7.1e+01 0.0e+00",
            "3 1.00000e+03 2.50001e+01 1.5e+00 1.0e+01 -7.2e+01 0.0e+00",
            "4 1.00500e+03 2.49999e+01 1.5e+00 1.0e+01 -7.3e+01 0.0e+00",
        ]
    )
    f = tmp_path / "noisy.p2m"
    f.write_text(text + "\n")
    assert read_p2m(f).resolution_m == pytest.approx(1e-2)
    m = import_p2m([f])
    assert m.shape == (2, 2) and m.cell_size_m == pytest.approx(5.0, abs=0.01)
    assert m.sinr_db[0, 0] == pytest.approx(-70.0 + 95.0, abs=1e-4)
    assert m.sinr_db[1, 1] == pytest.approx(-73.0 + 95.0, abs=1e-4)


def test_grid_from_points_rejects_irregular_and_duplicates() -> None:
    with pytest.raises(UserError, match="not on a regular grid"):
        grid_from_points([0.0, 5.0, 10.0, 13.0], [0.0, 0.0, 0.0, 0.0], [1, 2, 3, 4])
    with pytest.raises(UserError, match="several receivers at the same position"):
        grid_from_points([0.0, 5.0, 5.0], [0.0, 0.0, 0.0], [1, 2, 3])


# ---------------------------------------------------------------------- import


def test_missing_and_unreached_receivers_interpolated_from_their_neighbours(
    tmp_path: Path,
) -> None:
    pts = grid_points(4, 4)
    # a linear field (SINR = ix + 2 iy dB): any interpolation between neighbours recovers it
    # exactly, while the map's median (4.5 dB) would not
    sinr = {rid: float((rid - 1) % 4 + 2 * ((rid - 1) // 4)) for rid, _, _ in pts}
    sinr[6] = -250.0  # receiver (iy 1, ix 1): present, no transmitter reached it
    # receiver 11 (iy 2, ix 2) missing
    f = write_p2m(tmp_path / "s.p2m", sinr_rows(pts, sinr, skip={11}), header=[SINR_HEADER])
    m = import_p2m([f], threshold_db=0.0)
    assert m.shape == (4, 4) and m.cell_size_m == 5.0
    assert m.sinr_db[1, 1] == pytest.approx(1 + 2 * 1, abs=1e-5)  # unreached receiver
    assert m.sinr_db[2, 2] == pytest.approx(2 + 2 * 2, abs=1e-5)  # missing receiver
    assert m.sinr_db[0, 0] == np.float32(0.0) and m.sinr_db[3, 1] == np.float32(7.0)
    assert m.meta["gap_fraction"] == pytest.approx(2 / 16)
    filled = m.meta["gaps_filled"]
    assert filled["missing_receivers"] == 1 and filled["unreached_receivers"] == 1
    assert "linear" in filled["method"]
    assert m.meta["kind"] == "sinr" and m.meta["noise_dbm"] is None
    assert m.meta["transmitters"] is None
    expected = -np.expm1(-(10 ** (-3.0 / 10)))  # Rayleigh, 0 dB threshold, SINR 3 dB
    assert m.outage[1, 1] == pytest.approx(expected, rel=1e-5)


def test_a_gap_outside_the_present_receivers_takes_the_nearest(tmp_path: Path) -> None:
    pts = grid_points(3, 1)
    f = write_p2m(
        tmp_path / "s.p2m", sinr_rows(pts, {1: 3.0, 2: 9.0, 3: -250.0}), header=[SINR_HEADER]
    )
    m = import_p2m([f])
    assert m.sinr_db[0, 2] == np.float32(9.0)  # collinear receivers: the nearest one


def test_two_transmitters_sinr_by_hand(tmp_path: Path) -> None:
    pts = grid_points(2, 2, dx=10.0, x0=0.0, y0=0.0)
    a = {1: -70.0, 2: -60.0, 3: -250.0, 4: -75.0}
    b = {1: -80.0, 2: -65.0, 3: -250.0}  # receiver 4 missing from b
    fa = write_p2m(tmp_path / "ottawa_tx1.p2m", power_rows(pts, a))
    fb = write_p2m(tmp_path / "ottawa_tx2.p2m", power_rows(pts, b, skip={4}), sci=True)
    m = import_p2m([fa, fb], noise_dbm=-95.0)
    noise = mw(-95.0)
    assert m.sinr_db[0, 0] == pytest.approx(-70.0 - db(mw(-80.0) + noise), abs=1e-4)
    assert m.sinr_db[0, 1] == pytest.approx(-60.0 - db(mw(-65.0) + noise), abs=1e-4)
    assert m.sinr_db[1, 1] == pytest.approx(-75.0 + 95.0, abs=1e-4)  # no interferer there
    # receiver 3 (iy 1, ix 0): no transmitter reached it; outside the hull of the three
    # others, so it takes the value of one of its two nearest (equidistant) neighbours
    neighbours = [-70.0 - db(mw(-80.0) + noise), 20.0]
    assert min(abs(m.sinr_db[1, 0] - v) for v in neighbours) < 1e-4
    assert m.meta["transmitters"] == 2 and m.meta["gap_fraction"] == 0.25
    assert m.meta["files"] == ["ottawa_tx1.p2m", "ottawa_tx2.p2m"]
    assert m.meta["source"] == "wireless-insite-p2m" and m.meta["noise_dbm"] == -95.0
    assert m.name == "ottawa_tx"

    sir = import_p2m([fa, fb], noise_dbm=None)
    assert sir.sinr_db[0, 0] == pytest.approx(10.0, abs=1e-4)
    assert sir.sinr_db[0, 1] == pytest.approx(5.0, abs=1e-4)


def test_three_transmitters_sinr_by_hand(tmp_path: Path) -> None:
    pts = grid_points(3, 1, dx=5.0)
    p = [{1: -60.0, 2: -90.0, 3: -71.0}, {1: -70.0, 2: -85.0, 3: -70.0}, {1: -73.0, 2: -88.0}]
    files = [
        write_p2m(tmp_path / f"tx{i}.p2m", power_rows(pts, pw, skip={3} if i == 2 else ()))
        for i, pw in enumerate(p)
    ]
    m = import_p2m(files, noise_dbm=-100.0, k_factor_db=15.0)
    n = mw(-100.0)
    assert m.shape == (1, 3)
    assert m.sinr_db[0, 0] == pytest.approx(-60.0 - db(mw(-70.0) + mw(-73.0) + n), abs=1e-4)
    assert m.sinr_db[0, 1] == pytest.approx(-85.0 - db(mw(-90.0) + mw(-88.0) + n), abs=1e-4)
    assert m.sinr_db[0, 2] == pytest.approx(-70.0 - db(mw(-71.0) + n), abs=1e-4)
    assert m.meta["transmitters"] == 3


def test_geometry_altitude_and_rescaling(tmp_path: Path) -> None:
    pts = grid_points(4, 3, dx=2.0, x0=-300.0, y0=50.0)
    sinr = {rid: float(rid) for rid, _, _ in pts}
    f = write_p2m(tmp_path / "g.p2m", sinr_rows(pts, sinr, z=37.5), header=[SINR_HEADER])
    m = import_p2m([f])
    assert m.shape == (3, 4) and m.cell_size_m == 2.0 and m.origin_m == (0.0, 0.0)
    assert m.altitude_m == 37.5 and m.extent_m == (0.0, 8.0, 0.0, 6.0)
    assert m.meta["scene_origin_m"] == [-301.0, 49.0]
    assert m.sinr_db[0, 3] == 4.0 and m.sinr_db[2, 0] == 9.0  # row = y, column = x

    same_shape = import_p2m([f], area_m=(40.0, 30.0), altitude_m=80.0)
    assert same_shape.shape == (3, 4) and same_shape.cell_size_m == 10.0
    assert same_shape.extent_m == (0.0, 40.0, 0.0, 30.0) and same_shape.altitude_m == 80.0
    assert np.array_equal(same_shape.sinr_db, m.sinr_db)

    finer = import_p2m([f], area_m=(80.0, 60.0), cell_size_m=5.0)
    assert finer.shape == (12, 16) and finer.extent_m == (0.0, 80.0, 0.0, 60.0)
    assert finer.sinr_db.min() >= 1.0 - 1e-5 and finer.sinr_db.max() <= 12.0 + 1e-5

    resampled = import_p2m([f], cell_size_m=1.0)
    assert resampled.shape == (6, 8) and resampled.extent_m == (0.0, 8.0, 0.0, 6.0)


def test_round_trip_save_load(tmp_path: Path) -> None:
    pts = grid_points(3, 2)
    fa = write_p2m(tmp_path / "a.p2m", power_rows(pts, {i: -60.0 - i for i in range(1, 7)}))
    fb = write_p2m(tmp_path / "b.p2m", power_rows(pts, -75.0))
    m = import_p2m([fa, fb], name="rosslyn")
    loaded = RadioMap.load(m.save(tmp_path / "out" / "rosslyn.npz"))
    assert loaded.name == "rosslyn" and loaded.meta == m.meta
    assert np.array_equal(loaded.sinr_db, m.sinr_db) and np.array_equal(loaded.outage, m.outage)
    assert loaded.cell_size_m == m.cell_size_m and loaded.altitude_m == m.altitude_m


def test_import_command(tmp_path: Path) -> None:
    pts = grid_points(2, 2)
    f = write_p2m(tmp_path / "s.p2m", sinr_rows(pts, {1: 0.0, 2: 1.0, 3: 2.0, 4: 3.0}))
    out = tmp_path / "maps" / "s"
    m = import_p2m_command([str(f)], str(out), area_m="20x20", threshold_db="1.5", kind=None)
    assert (tmp_path / "maps" / "s.npz").is_file()
    assert m.shape == (2, 2) and m.cell_size_m == 10.0
    assert RadioMap.load(tmp_path / "maps" / "s.npz").meta["kind"] == "sinr"
    pa = write_p2m(tmp_path / "pa.p2m", power_rows(pts, -70.0))
    pb = write_p2m(tmp_path / "pb.p2m", power_rows(pts, -80.0))
    out2 = tmp_path / "pab.npz"
    default = import_p2m_command([str(pa), str(pb)], str(out2), noise_dbm=None)
    assert default.meta["noise_dbm"] == -95.0  # None = flag not given
    sir = import_p2m_command([str(pa), str(pb)], str(out2), noise_dbm="none", cell_size_m="5")
    assert sir.meta["noise_dbm"] is None and np.allclose(sir.sinr_db, 10.0)
    assert RadioMap.load(out2).meta["noise_dbm"] is None
    with pytest.raises(UserError, match=r"unknown option.*colour"):
        import_p2m_command([str(f)], str(out), colour="red")
    with pytest.raises(UserError, match=r"at least one .p2m file"):
        import_p2m_command([], str(out))
    with pytest.raises(UserError, match="area_m must be"):
        import_p2m_command([str(f)], str(out), area_m="20")


# ---------------------------------------------------------------------- errors


def _expect(path: Path, match: str, **kwargs) -> None:
    with pytest.raises(UserError, match=match) as info:
        import_p2m([path], **kwargs)
    assert path.name in str(info.value)


def test_malformed_rows(tmp_path: Path) -> None:
    good = "1 0 0 100 10 -70 0\n2 5 0 100 10 -71 0\n"
    cases = {
        "word.p2m": (good + "3 10 0 100 10 abc 0\n", r"word\.p2m:3: value 'abc' is not a number"),
        "x.p2m": (good + "3 1O 0 100 10 -70 0\n", r"x\.p2m:3: x '1O' is not a number"),
        "id.p2m": ("1.5 0 0 100 10 -70 0\n", r"id\.p2m:1: receiver id '1.5' is not an integer"),
        "five.p2m": ("# h\n1 0 0 100 10\n", r"five\.p2m:2: .* found 5"),
        "mixed.p2m": (good + "3 10 0 100 10 -70\n", r"mixed\.p2m:3: wrong number of columns"),
        "nan.p2m": (good + "3 10 0 100 10 nan 0\n", r"nan\.p2m:3: value is 'nan'.*finite"),
        "inf.p2m": ("1 0 0 inf 10 -70 0\n", r"inf\.p2m:1: z is 'inf'"),
        "dup.p2m": (good + "2 10 0 100 10 -70 0\n", r"dup\.p2m:3: receiver id 2 appears twice"),
        "text.p2m": ("hello\n" + good, r"text\.p2m:1: expected the number of points"),
        "empty.p2m": ("", r"empty\.p2m: no receiver rows"),
        "header_only.p2m": ("# a\n# b\n\n", r"header_only\.p2m: no receiver rows"),
    }
    for fname, (text, match) in cases.items():
        f = tmp_path / fname
        f.write_text(text)
        _expect(f, match)


def test_missing_file_and_directory(tmp_path: Path) -> None:
    with pytest.raises(UserError, match=r"not found: .*nope\.p2m"):
        import_p2m([tmp_path / "nope.p2m"])
    with pytest.raises(UserError, match="is not a file"):
        read_p2m(tmp_path)
    with pytest.raises(UserError, match=r"no .p2m file given"):
        import_p2m([])


def test_mismatched_grids(tmp_path: Path) -> None:
    pts = grid_points(3, 3, dx=5.0)
    ref = write_p2m(tmp_path / "ref.p2m", power_rows(pts, -70.0))
    shifted = [(rid, x + 2.5, y, z) for rid, x, y, z in [(*p, 0) for p in pts]]
    off = write_p2m(tmp_path / "off.p2m", power_rows([s[:3] for s in shifted], -80.0))
    with pytest.raises(
        UserError,
        match=r"off\.p2m and .*ref\.p2m are not on one receiver grid: x coordinates offset by 2.5",
    ):
        import_p2m([ref, off])
    coarse = write_p2m(tmp_path / "coarse.p2m", power_rows(grid_points(2, 2, dx=10.0), -80.0))
    with pytest.raises(UserError, match=r"coarse\.p2m and .* x spacing 10 m vs 5 m"):
        import_p2m([ref, coarse])
    swapped = [(4 - rid if rid < 4 else rid, x, y) for rid, x, y in pts]  # ids 1, 3 swapped
    sw = write_p2m(tmp_path / "swapped.p2m", power_rows(swapped, -80.0))
    with pytest.raises(UserError, match=r"swapped\.p2m: receiver 1 is at \(110, -50, 100\)"):
        import_p2m([ref, sw])


def test_bad_combinations_and_options(tmp_path: Path) -> None:
    pts = grid_points(2, 2)
    pw = write_p2m(tmp_path / "pw.p2m", power_rows(pts, -70.0))
    s1 = write_p2m(tmp_path / "s1.p2m", sinr_rows(pts, dict.fromkeys(range(1, 5), 1.0)))
    s2 = write_p2m(tmp_path / "s2.p2m", sinr_rows(pts, dict.fromkeys(range(1, 5), 2.0)))
    with pytest.raises(UserError, match=r"mix power and SINR.*pw\.p2m: power.*s1\.p2m: sinr"):
        import_p2m([pw, s1])
    with pytest.raises(UserError, match="2 SINR files given"):
        import_p2m([s1, s2])
    _expect(pw, "SIR is undefined", noise_dbm=None)
    dead = write_p2m(tmp_path / "dead.p2m", power_rows(pts, -250.0))
    _expect(dead, "no receiver was reached")
    with pytest.raises(UserError, match=r"unknown .p2m kind 'dbm'"):
        import_p2m([pw], kind="dbm")
    with pytest.raises(UserError, match="cell_size_m must be a finite number > 0"):
        import_p2m([pw], cell_size_m=0.0)
    with pytest.raises(UserError, match="area_m must be"):
        import_p2m([pw], area_m=(10.0,))  # type: ignore[arg-type]
    one = write_p2m(tmp_path / "one.p2m", power_rows(pts[:1], -70.0))
    _expect(one, "single receiver position gives no grid spacing")
    assert import_p2m([one], cell_size_m=7.0).shape == (1, 1)
