"""Ray-traced city maps: the shipped maps (no Sionna needed) and small real ray-tracing runs."""

import glob
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from uavoran.errors import UserError
from uavoran.radio import raytrace
from uavoran.radio.antenna import ArrayConfig, array_gain_db
from uavoran.radio.radiomap import RadioMap

NAMES = ["munich", "etoile", "florence", "san_francisco"]


def require_raytracing() -> None:
    """Skip when Sionna RT (or Dr.Jit's libLLVM) is missing, unless UAVORAN_REQUIRE_RAYTRACING
    is set (CI sets it): then a missing ray tracer fails the test instead of hiding it."""
    try:
        raytrace._import_sionna()
    except raytrace.RaytracingUnavailableError as exc:
        if os.environ.get("UAVORAN_REQUIRE_RAYTRACING"):
            pytest.fail(f"ray tracing is required here but unavailable: {exc}")
        pytest.skip(f"ray tracing unavailable: {exc}")


# ---------------------------------------------------------------------- shipped maps
@pytest.mark.parametrize("name", NAMES)
def test_shipped_map_is_sane(name):
    path = raytrace.SHIPPED_DIR / f"{name}.npz"
    assert path.is_file()
    assert path.stat().st_size < 2.5e6
    rm = raytrace.load_shipped(name)
    assert isinstance(rm, RadioMap)
    assert rm.name == name
    assert rm.cell_size_m == 5.0
    assert rm.origin_m == (0.0, 0.0)
    ny, nx = rm.shape
    assert 100 <= ny <= 250 and 100 <= nx <= 250
    assert np.all(np.isfinite(rm.sinr_db))
    assert rm.outage.min() >= 0.0 and rm.outage.max() <= 1.0
    assert rm.building_height_m is not None and rm.building_height_m.shape == rm.shape
    assert np.all(np.isfinite(rm.building_height_m)) and rm.building_height_m.min() >= 0.0

    stats = rm.stats()
    assert 0.1 < stats["mean_outage"] < 0.7
    assert 0.2 < stats["coverage_fraction"] < 0.95  # a mix of good and outage cells
    assert stats["nofly_fraction"] < 0.3

    meta = rm.meta
    cfg = raytrace.SCENES[name]
    assert meta["source"] == "sionna-rt" and meta["scene"] == cfg.scene
    assert rm.altitude_m == cfg.altitude_m
    assert meta["frequency_hz"] == cfg.frequency_hz
    assert meta["tx_power_dbm"] == cfg.tx_power_dbm
    assert meta["max_depth"] >= 1 and meta["samples_per_tx"] >= 10**6
    assert meta["sionna_rt_version"]
    assert 0.0 <= meta["gap_fraction"] < 0.1
    assert meta["scene_origin_m"] == [cfg.area_m[0], cfg.area_m[2]]
    sites = np.asarray(meta["sites_m"])
    assert sites.shape == (len(cfg.sites_m), 3)
    assert np.all(rm.contains(sites[:, :2]))
    # sites in the map frame are the configured scene positions shifted by the crop corner
    np.testing.assert_allclose(
        sites[:, :2] + np.asarray(meta["scene_origin_m"]), np.asarray(cfg.sites_m)[:, :2]
    )
    # the antenna stands above the roof under it
    cells = rm.to_cell(sites[:, :2])
    assert np.all(rm.building_height_m[cells[:, 0], cells[:, 1]] < sites[:, 2])


def test_load_shipped_unknown_name():
    with pytest.raises(UserError, match="shipped"):
        raytrace.load_shipped("atlantis")
    with pytest.raises(UserError, match="munich"):
        raytrace.scene_config("atlantis")


def test_scene_configs_are_consistent():
    assert set(raytrace.SCENES) == set(NAMES)
    for cfg in raytrace.SCENES.values():
        x0, x1, y0, y1 = cfg.area_m
        assert 600 <= x1 - x0 <= 1000 and 600 <= y1 - y0 <= 1000
        assert 3 <= len(cfg.sites_m) <= 5
        assert len(cfg.sectors) == 3 * len(cfg.sites_m)
        for x, y, z in cfg.sites_m:
            assert x0 < x < x1 and y0 < y < y1 and 0 < z < cfg.altitude_m
        assert -96.0 < cfg.noise_dbm < -94.0  # kTB over 10 MHz + 9 dB noise figure


def test_shipped_maps_and_errors_without_sionna():
    """In a process where sionna / drjit / mitsuba cannot be imported: the shipped maps load,
    and ray tracing fails with the install hint."""
    code = textwrap.dedent(
        """
        import sys
        class Block:
            def find_spec(self, name, path=None, target=None):
                if name.split(".")[0] in {"sionna", "drjit", "mitsuba"}:
                    raise ImportError(f"No module named {name!r} (blocked)")
        sys.meta_path.insert(0, Block())
        from uavoran.radio import raytrace
        rm = raytrace.load_shipped("munich")
        assert rm.shape[0] > 0
        try:
            raytrace.raytrace_radiomap("munich", cell_size_m=50.0, progress=False)
        except raytrace.RaytracingUnavailableError as exc:
            msg = str(exc)
            assert "pip install 'uav-oran[raytracing]'" in msg and "libllvm19" in msg, msg
            assert isinstance(exc, ImportError)
        else:
            raise AssertionError("ray tracing without sionna did not fail")
        assert not any(m.split(".")[0] in {"sionna", "drjit", "mitsuba"} for m in sys.modules)
        print("ok")
        """
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().endswith("ok")


OLD_LIBLLVM = sorted(glob.glob("/usr/lib/x86_64-linux-gnu/libLLVM-1[45].so"))
"""A libLLVM older than Dr.Jit needs (Chromium's mesa brings 14 and 15)."""


@pytest.mark.skipif(not OLD_LIBLLVM, reason="no libLLVM 14 or 15 on this machine")
@pytest.mark.skipif(raytrace.sionna_rt_version() is None, reason="Sionna RT is not installed")
def test_an_old_libllvm_is_one_error_line_not_an_abort(tmp_path):
    # Dr.Jit loads libLLVM 14/15 and aborts the process (134, an LLVM dump): the command
    # finds it out in a child first and says so in one line, exit status 2
    env = {**os.environ, "DRJIT_LIBLLVM_PATH": OLD_LIBLLVM[-1]}
    code = "from services.cli import main; raise SystemExit(main())"
    command = ["radiomap", "raytrace", "--scene", "munich", "--out", str(tmp_path / "m.npz")]
    run = subprocess.run(
        [sys.executable, "-c", code, *command], env=env, capture_output=True, text=True
    )
    lines = run.stderr.strip().splitlines()
    assert run.returncode == 2, run.stderr[-2000:]
    assert len(lines) == 1 and lines[0].startswith("error: ray tracing needs"), lines
    assert "it needs libLLVM >= 16" in lines[0] and OLD_LIBLLVM[-1] in lines[0]


# ---------------------------------------------------------------------- real ray tracing
@pytest.mark.raytracing
def test_raytrace_coarse_map():
    require_raytracing()
    cfg = raytrace.SCENES["etoile"]
    rm = raytrace.raytrace_radiomap(
        "etoile", cell_size_m=30.0, samples_per_tx=10**5, max_depth=2, progress=False
    )
    nx = round((cfg.area_m[1] - cfg.area_m[0]) / 30.0)
    ny = round((cfg.area_m[3] - cfg.area_m[2]) / 30.0)
    assert rm.shape == (ny, nx)
    assert np.all(np.isfinite(rm.sinr_db)) and np.all(np.isfinite(rm.outage))
    assert rm.outage.min() >= 0.0 and rm.outage.max() <= 1.0
    assert 0.05 < rm.stats()["mean_outage"] < 0.8
    assert rm.outage.min() < 0.05 and rm.outage.max() > 0.9  # good and outage cells
    assert rm.building_height_m is not None and rm.building_height_m.max() > 20.0
    assert rm.meta["samples_per_tx"] == 10**5 and rm.meta["gap_fraction"] < 0.2
    assert np.all(rm.contains(np.asarray(rm.meta["sites_m"])[:, :2]))


@pytest.mark.raytracing
def test_raytraced_los_gain_matches_free_space_times_array_pattern():
    """LoS-only ray tracing equals free-space loss times the 3GPP array gain of each sector
    in the cells that see it: checks site positions, sector azimuths, electrical tilt sign,
    frequency and the grid/frame alignment in one go."""
    require_raytracing()
    name, cell = "etoile", 20.0
    cfg = raytrace.SCENES[name]
    gains = raytrace.trace_path_gains(
        name, cell_size_m=cell, samples_per_tx=2 * 10**5, max_depth=0, progress=False
    )
    nx, ny, xs, ys = raytrace._grid(cfg.area_m, cell)
    assert gains.shape == (len(cfg.sectors), ny, nx)
    X, Y = np.meshgrid(xs, ys)
    lam = 299_792_458.0 / cfg.frequency_hz
    array = ArrayConfig(n_vertical=cfg.num_rows, tilt_theta_deg=90.0 + cfg.tilt_deg)
    for k, (site, azimuth) in enumerate(cfg.sectors):
        sx, sy, sz = cfg.sites_m[site]
        dz = cfg.altitude_m - sz
        d = np.sqrt((X - sx) ** 2 + (Y - sy) ** 2 + dz**2)
        theta = np.degrees(np.arccos(dz / d))
        phi = (np.degrees(np.arctan2(Y - sy, X - sx)) - azimuth + 180.0) % 360.0 - 180.0
        expected_db = array_gain_db(theta, phi, array) + 20 * np.log10(lam / (4 * np.pi * d))
        hit = gains[k] > 0
        assert hit.mean() > 0.9  # at 80 m over 20-25 m roofs nearly every cell sees the site
        diff = 10 * np.log10(gains[k][hit]) - expected_db[hit]
        assert abs(np.median(diff)) < 0.5, (k, np.median(diff))
        assert np.percentile(np.abs(diff), 75) < 2.0


@pytest.mark.raytracing
def test_building_height_maps():
    require_raytracing()
    sf = raytrace.load_scene("san_francisco")
    bb = sf.mi_scene.bbox()
    area = (float(bb.min[0]), float(bb.max[0]), float(bb.min[1]), float(bb.max[1]))
    heights = raytrace.building_height_map(sf, area, 5.0)
    assert heights.shape == raytrace._grid(area, 5.0)[1::-1]
    assert 100.0 < heights.max() < 180.0  # the tallest roof, ~171 m
    etoile = raytrace.load_scene("etoile")
    h = raytrace.building_height_map(etoile, raytrace.SCENES["etoile"].area_m, 10.0)
    assert np.median(h) == 0.0  # flat ground (streets, the square) reads 0
    assert 40.0 < h.max() <= 51.0  # the Arc de Triomphe, 50 m
    assert 0.2 < np.mean(h > 10.0) < 0.6  # the blocks
