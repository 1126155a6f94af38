"""Radio maps of simulated cities: buildings + ground O-RUs -> :class:`RadioMap`."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from uavoran.radio.channel import (
    ChannelConfig,
    SiteLayout,
    fading_power_gains,
    mean_received_power_w,
    outage_probability,
)
from uavoran.radio.city import CityConfig, generate_buildings, line_of_sight, rasterize_heights
from uavoran.radio.radiomap import RadioMap


@dataclass(frozen=True)
class SimulatedCity:
    """Everything that defines a simulated city's radio map, apart from the random seed.

    Attributes:
        city: building statistics and layout.
        sites: ground O-RU sites and sectors.
        channel: link parameters.
        altitude_m: UAV altitude [m].
        cell_size_m: grid spacing [m]; grid points run from 0 to ``city.size_m`` inclusive.
        los_model: "geometric" (roof height vs the link) or "snarm" (see :func:`line_of_sight`).
    """

    city: CityConfig = field(default_factory=CityConfig)
    sites: SiteLayout = field(default_factory=SiteLayout)
    channel: ChannelConfig = field(default_factory=ChannelConfig)
    altitude_m: float = 100.0
    cell_size_m: float = 10.0
    los_model: str = "geometric"


def simulate_radiomap(spec: SimulatedCity, seed: int = 0, name: str = "simulated") -> RadioMap:
    """Generate the building height map and the outage map of one random city.

    The grid has ``size / cell + 1`` points per side, centred on 0, cell, ..., size (201 x 201
    for 2 km at 10 m). ``seed`` draws the building heights and the fading samples.
    """
    rng_city, rng_fading = (np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(2))
    n = round(spec.city.size_m / spec.cell_size_m) + 1
    coords_m = np.arange(n) * spec.cell_size_m
    origin_m = (-spec.cell_size_m / 2, -spec.cell_size_m / 2)
    buildings = generate_buildings(spec.city, rng_city)
    height_m = rasterize_heights(buildings, coords_m, coords_m)

    gx, gy = np.meshgrid(coords_m, coords_m)
    points_m = np.column_stack([gx.ravel(), gy.ravel(), np.full(gx.size, spec.altitude_m)])
    sites_m = spec.sites.sites_xyz_m()
    los = line_of_sight(height_m, origin_m, spec.cell_size_m, points_m, sites_m, spec.los_model)
    power_w = mean_received_power_w(points_m, sites_m, los, spec.sites, spec.channel)
    n_sectors = len(spec.sites.sector_boresights_deg)
    los_sector = np.repeat(los, n_sectors, axis=1)
    rician, rayleigh = fading_power_gains(
        spec.channel.fading_samples, power_w.shape[1], spec.channel.k_factor_db, rng_fading
    )
    noise_w = 0.0 if spec.channel.noise_dbm is None else 10.0 ** (spec.channel.noise_dbm / 10 - 3)
    outage, best = outage_probability(
        power_w, los_sector, rician, rayleigh, spec.channel.sir_threshold_db, noise_w
    )
    serving_w = power_w[np.arange(len(best)), best]
    sinr_db = 10.0 * np.log10(serving_w / (power_w.sum(axis=1) - serving_w + noise_w))
    return RadioMap(
        sinr_db=sinr_db.reshape(n, n),
        outage=outage.reshape(n, n),
        cell_size_m=spec.cell_size_m,
        origin_m=origin_m,
        altitude_m=spec.altitude_m,
        name=name,
        meta={
            "source": "simulated-city",
            "seed": seed,
            "spec": asdict(spec),
            "sites_m": sites_m.tolist(),
            "n_buildings": len(buildings.heights_m),
            "los_fraction": float(los.mean()),
            "sinr": "mean SIR of the serving sector, no fading"
            if spec.channel.noise_dbm is None
            else "mean SINR of the serving sector, no fading",
        },
        building_height_m=height_m,
    )
