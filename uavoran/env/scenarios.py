"""Named, reproducible scenarios: a radio map plus launch area, target area and S_max.

Simulated cities (2 x 2 km, 10 m grid, regenerated from their seed and cached on disk):

- ``base``: SNARM's dense-urban reference city, the pre-training environment.
- ``env1``: lower but more densely packed buildings (4 x 4 blocks, 750/km^2, Rayleigh 20 m,
  capped at 40 m), same O-RU sites, launch and target areas in the other two corners.
- ``env2``: low-rise residential (5 x 5 blocks, 20 m houses, capped at 25 m), a different O-RU
  layout (5 sites, rotated sectors), and a target area closer to the launch area.

Ray-traced real cities (Sionna RT, shipped precomputed in ``uavoran/radio/data``): ``munich``,
``etoile``, ``florence``, ``san_francisco``.

Any other city: a scenario file, a path ending in ``.toml`` (:mod:`uavoran.env.scenario_file`),
or a scenario registered in this process (:func:`register`), which a service may also fetch
by name when it is first asked for (:func:`add_resolver`).
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import threading
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np

from uavoran.env.generated import PREFIX, generated_city, generated_seed, pool_names
from uavoran.errors import UserError
from uavoran.paths import child
from uavoran.radio.channel import SiteLayout
from uavoran.radio.city import CityConfig
from uavoran.radio.map_error import MapError
from uavoran.radio.radiomap import RadioMap
from uavoran.radio.simulated import SimulatedCity, simulate_radiomap


@dataclass(frozen=True)
class Area:
    """An axis-aligned rectangle ``[x_min_m, x_max_m] x [y_min_m, y_max_m]`` [m]."""

    x_min_m: float
    x_max_m: float
    y_min_m: float
    y_max_m: float

    def contains(self, xy_m: np.ndarray) -> np.ndarray:
        """Whether points ``(..., 2)`` [m] lie in the area (borders included)."""
        xy = np.asarray(xy_m)
        return (
            (xy[..., 0] >= self.x_min_m)
            & (xy[..., 0] <= self.x_max_m)
            & (xy[..., 1] >= self.y_min_m)
            & (xy[..., 1] <= self.y_max_m)
        )

    def sample(self, rng: np.random.Generator, size: tuple[int, ...]) -> np.ndarray:
        """Uniform points ``(*size, 2)`` [m] in the area."""
        x = rng.uniform(self.x_min_m, self.x_max_m, size)
        y = rng.uniform(self.y_min_m, self.y_max_m, size)
        return np.stack([x, y], axis=-1)

    def to_dict(self) -> dict[str, float]:
        """JSON-able form."""
        return asdict(self)


@dataclass(frozen=True)
class Scenario:
    """A named environment.

    Attributes:
        name: scenario name.
        description: one line for listings.
        launch_area: where episodes start [m].
        target_area: where the M users are drawn [m].
        max_steps: S_max, the step budget (battery) of an episode.
        simulated: the city specification for simulated scenarios; None for the others.
        seed: seed of the simulated city.
        scenario_file: the resolved path of the TOML file a file scenario was read from
            (:mod:`uavoran.env.scenario_file`), where its radio map is named; None for the
            built-in scenarios.
        registered_map: the radio map of a registered scenario (:func:`register`); None
            for the others.
        map_error: the error between the scenario's radio map (the map a UAV is given) and
            the true one (:mod:`uavoran.radio.map_error`), where the scenario sets it (a
            scenario file's ``[map_error]`` table); an env's own ``map_error_*`` settings
            take precedence (:class:`~uavoran.env.config.EnvConfig`). None: no error.
    """

    name: str
    description: str
    launch_area: Area
    target_area: Area
    max_steps: int
    simulated: SimulatedCity | None = None
    seed: int = 0
    scenario_file: str | None = None
    registered_map: RadioMap | None = field(default=None, repr=False, compare=False)
    map_error: MapError | None = None

    @property
    def source(self) -> str:
        """``"simulated"``, ``"raytraced"``, ``"file"`` (a scenario file's map) or
        ``"registered"`` (:func:`register`)."""
        if self.registered_map is not None:
            return "registered"
        if self.scenario_file is not None:
            return "file"
        return "simulated" if self.simulated is not None else "raytraced"

    def areas(self) -> dict[str, tuple[float, float, float, float]]:
        """The launch and target rectangles, ``name -> (x_min, x_max, y_min, y_max)`` [m], as
        :func:`uavoran.plots.plot_radiomap` takes them."""
        return {
            name: (a.x_min_m, a.x_max_m, a.y_min_m, a.y_max_m)
            for name, a in (("launch", self.launch_area), ("target", self.target_area))
        }

    def radio_map(self) -> RadioMap:
        """The scenario's radio map (generated once per process, cached on disk; a scenario
        file's map is read once per process)."""
        if self.registered_map is not None:
            return self.registered_map
        if self.scenario_file is not None:
            from uavoran.env.scenario_file import scenario_file_map

            return scenario_file_map(self.scenario_file)
        return _radio_map(self.name)

    def to_dict(self) -> dict[str, Any]:
        """JSON-able description (without the map arrays)."""
        rm = self.radio_map()
        return {
            "name": self.name,
            "description": self.description,
            "source": self.source,
            "size_m": list(rm.size_m),
            "cell_size_m": rm.cell_size_m,
            "altitude_m": rm.altitude_m,
            "max_steps": self.max_steps,
            "launch_area": self.launch_area.to_dict(),
            "target_area": self.target_area.to_dict(),
            "sites_m": rm.meta.get("sites_m", []),
        }

    def definition(self) -> dict[str, Any]:
        """The keys of a scenario file, without its map: ``name``, ``description``,
        ``max_steps`` and the two areas as tables (:mod:`uavoran.env.scenario_file`)."""
        return {
            "name": self.name,
            "description": self.description,
            "max_steps": self.max_steps,
            "launch_area": self.launch_area.to_dict(),
            "target_area": self.target_area.to_dict(),
        }


_ENV2_SITES = SiteLayout(
    positions_m=(
        (500.0, 500.0),
        (1500.0, 500.0),
        (1000.0, 1000.0),
        (500.0, 1500.0),
        (1500.0, 1500.0),
    ),
    sector_boresights_deg=(-90.0, 30.0, 150.0),
)

SCENARIOS: dict[str, Scenario] = {
    s.name: s
    for s in (
        Scenario(
            name="base",
            description="dense urban (SNARM reference city), the pre-training environment",
            launch_area=Area(100.0, 400.0, 100.0, 400.0),
            target_area=Area(1400.0, 1900.0, 1400.0, 1900.0),
            max_steps=500,
            simulated=SimulatedCity(),
            seed=0,
        ),
        Scenario(
            name="env1",
            description="lower but more densely packed buildings",
            launch_area=Area(100.0, 400.0, 1600.0, 1900.0),
            target_area=Area(1400.0, 1900.0, 100.0, 600.0),
            max_steps=500,
            simulated=SimulatedCity(
                city=CityConfig(
                    built_up_ratio=0.5,
                    buildings_per_km2=600.0,
                    height_scale_m=20.0,
                    max_height_m=40.0,
                    blocks_per_side=4,
                )
            ),
            seed=1,
        ),
        Scenario(
            name="env2",
            description="low-rise residential, different O-RU layout, closer target area",
            launch_area=Area(100.0, 400.0, 100.0, 400.0),
            target_area=Area(900.0, 1300.0, 900.0, 1300.0),
            max_steps=300,
            simulated=SimulatedCity(
                city=CityConfig(
                    built_up_ratio=0.2,
                    buildings_per_km2=400.0,
                    height_scale_m=10.0,
                    max_height_m=25.0,
                    blocks_per_side=5,
                ),
                sites=_ENV2_SITES,
            ),
            seed=2,
        ),
        *(
            Scenario(
                name=name,
                description=description,
                launch_area=Area(*launch),
                target_area=Area(*target),
                max_steps=max_steps,
            )
            for name, description, launch, target, max_steps in (
                (
                    "munich",
                    "Munich centre (Sionna RT scene), 1000 x 700 m at 100 m",
                    (50.0, 250.0, 50.0, 250.0),
                    (700.0, 950.0, 400.0, 650.0),
                    300,
                ),
                (
                    "etoile",
                    "Paris, Place de l'Etoile (Sionna RT scene), 840 x 660 m at 80 m",
                    (50.0, 250.0, 50.0, 250.0),
                    (550.0, 800.0, 380.0, 620.0),
                    250,
                ),
                (
                    "florence",
                    "Florence centre, the Duomo (Sionna RT scene), 900 x 900 m at 100 m",
                    (50.0, 250.0, 650.0, 850.0),
                    (600.0, 850.0, 50.0, 300.0),
                    300,
                ),
                (
                    "san_francisco",
                    "San Francisco hills (Sionna RT scene), 1000 x 800 m at 90 m",
                    (50.0, 250.0, 550.0, 750.0),
                    (700.0, 950.0, 100.0, 350.0),
                    300,
                ),
            )
        ),
    )
}


NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,63}")
"""What a scenario of a file or a registered one may be called: 1-64 letters, digits, ``_``,
``.`` or ``-``, starting with a letter or digit (never a path)."""

Resolver = Callable[[str], tuple[Scenario, RadioMap] | None]
"""Finds a scenario this process does not know by name (a service asks the Shared Data
Layer): its definition and map, or None when there is no such scenario."""

_REGISTERED: dict[str, Scenario] = {}
_RESOLVERS: list[Resolver] = []
_LOCK = threading.Lock()


def is_library(name: str) -> bool:
    """Whether ``name`` is the library's: a named scenario, a generated city or a pool."""
    return name in SCENARIOS or generated_seed(name) is not None or pool_names(name) != (name,)


def register(scenario: Scenario, radio_map: RadioMap) -> Scenario:
    """Make ``scenario``, flown on ``radio_map``, known to :func:`get_scenario` by its name in
    this process (again: the latest registration of a name wins); the registered scenario.
    Check it first (:func:`uavoran.env.scenario_file.scenario_from_table` does); a
    :class:`UserError` for a name of the library's or one that is not a scenario name."""
    if not NAME.fullmatch(scenario.name) or scenario.name.lower().endswith(".toml"):
        raise UserError(f"{scenario.name[:80]!r} is not a scenario name")
    if is_library(scenario.name):
        raise UserError(f"{scenario.name!r} is a built-in scenario; give the city its own name")
    if radio_map.name != scenario.name:
        radio_map = replace(radio_map, name=scenario.name)
    registered = replace(scenario, simulated=None, scenario_file=None, registered_map=radio_map)
    with _LOCK:
        _REGISTERED[scenario.name] = registered
    return registered


def unregister(name: str) -> None:
    """Forget the registered scenario ``name`` (nothing if there is none)."""
    with _LOCK:
        _REGISTERED.pop(name, None)


def registered_names() -> list[str]:
    """The scenarios registered in this process, sorted."""
    with _LOCK:
        return sorted(_REGISTERED)


def add_resolver(resolver: Resolver) -> None:
    """Ask ``resolver`` for a valid scenario name :func:`get_scenario` does not know; what it
    finds is registered (resolvers are asked in the order added, until one finds it)."""
    with _LOCK:
        _RESOLVERS.append(resolver)


def remove_resolver(resolver: Resolver) -> None:
    """Stop asking ``resolver`` (nothing if it was not added)."""
    with _LOCK:
        if resolver in _RESOLVERS:
            _RESOLVERS.remove(resolver)


def _resolve(name: str) -> Scenario | None:
    if not NAME.fullmatch(name) or name.lower().endswith(".toml") or is_library(name):
        return None  # never a path, a key expression or a library name: nothing to ask for
    with _LOCK:
        resolvers = list(_RESOLVERS)
    for resolver in resolvers:
        found = resolver(name)
        if found is not None:
            scenario, radio_map = found
            if scenario.name != name:
                raise UserError(f"asked for scenario {name!r}, found {scenario.name!r}")
            return register(scenario, radio_map)
    return None


def export_registered(ref: str) -> list[dict[str, Any]]:
    """The registered scenarios among those ``ref`` names (one scenario or a pool) in a form
    another process can register again (:func:`import_registered`; a spawned child knows no
    registration): each one's :meth:`Scenario.definition` with ``radio_map``, the content of
    its ``.npz`` file. A name not registered yet is resolved here first."""
    found = []
    for name in pool_names(ref):
        if is_library(name) or name.lower().endswith(".toml"):
            continue
        scenario = get_scenario(name)
        if scenario.registered_map is not None:
            found.append(
                {**scenario.definition(), "radio_map": scenario.registered_map.to_npz_bytes()}
            )
    return found


def import_registered(entries: list[dict[str, Any]]) -> None:
    """Register the scenarios :func:`export_registered` exported (each checked again)."""
    from uavoran.env.scenario_file import scenario_from_table

    for entry in entries:
        register(*scenario_from_table(entry))


def get_scenario(name: str) -> Scenario:
    """The scenario called ``name`` (a named one, a generated city ``gen-<seed>``, see
    :mod:`uavoran.env.generated`, a registered one, see :func:`register`, or a scenario file:
    a path ending in ``.toml``, see :mod:`uavoran.env.scenario_file`, read once per resolved
    path); a :class:`UserError` listing the known ones otherwise. A name nothing here knows
    is looked for by the resolvers (:func:`add_resolver`), if any."""
    if name in SCENARIOS:
        return SCENARIOS[name]
    with _LOCK:
        registered = _REGISTERED.get(name)
    if registered is not None:
        return registered
    if name.lower().endswith(".toml"):
        from uavoran.env.scenario_file import load_scenario_file

        return load_scenario_file(name)
    seed = generated_seed(name)
    if seed is not None:
        return _generated_scenario(seed)
    resolved = _resolve(name)
    if resolved is not None:
        return resolved
    known = [*sorted(SCENARIOS), *registered_names()]
    raise UserError(
        f"unknown scenario {name[:80]!r}; known scenarios: {', '.join(known)}, "
        "gen-<seed> (a generated city), or a scenario file (.toml)"
    )


def get_named_scenario(name: str) -> Scenario:
    """:func:`get_scenario` for a name that came over the network: a named scenario, a
    generated city or a registered one, never a file on this machine (a :class:`UserError`
    for a ``.toml``)."""
    if name.lower().endswith(".toml"):
        raise UserError(
            f"scenario {name[:80]!r}: scenario files are read by the command line only; "
            "name a known scenario (GET /v1/scenarios)"
        )
    return get_scenario(name)


@cache
def _generated_scenario(seed: int) -> Scenario:
    spec, areas = generated_city(seed)
    return Scenario(
        name=f"{PREFIX}{seed}",
        description=f"generated city {seed} ({spec.city.size_m / 1000:g} km, for pre-training)",
        launch_area=Area(*areas["launch"]),
        target_area=Area(*areas["target"]),
        max_steps=int(areas["max_steps"]),
        simulated=spec,
        seed=GENERATED_SEED_OFFSET + seed,
    )


GENERATED_SEED_OFFSET = 10_000
"""A generated city's map is drawn from this plus its seed (the named ones use 0-2)."""


def cache_dir() -> Path:
    """Where generated radio maps are cached: ``$UAVORAN_CACHE_DIR`` or ``~/.cache/uavoran``."""
    return Path(os.environ.get("UAVORAN_CACHE_DIR", Path.home() / ".cache" / "uavoran"))


@cache
def _radio_map(name: str) -> RadioMap:
    scenario = get_scenario(name)
    if scenario.simulated is None:
        from uavoran.radio.raytrace import load_shipped

        return load_shipped(name)
    key = hashlib.sha256(
        json.dumps([asdict(scenario.simulated), scenario.seed, 1], sort_keys=True).encode()
    ).hexdigest()[:16]
    path = child(cache_dir() / "radiomaps", f"{name}-{key}", ".npz")
    if path.is_file():
        try:
            return RadioMap.load(path)
        except UserError:
            path.unlink(missing_ok=True)
    radio_map = simulate_radiomap(scenario.simulated, scenario.seed, name=name)
    try:
        tmp = path.with_suffix(".tmp.npz")
        radio_map.save(tmp)
        tmp.replace(path)
    except OSError:
        pass  # a read-only home is fine: the map is simply regenerated next time
    return radio_map
