import numpy as np
import pytest

from uavoran.env.scenarios import SCENARIOS, get_scenario
from uavoran.errors import UserError

SIMULATED = ["base", "env1", "env2"]


def test_unknown_scenario_names_the_known_ones():
    with pytest.raises(UserError, match=r"unknown scenario 'nowhere'.*base"):
        get_scenario("nowhere")


@pytest.mark.parametrize("name", SIMULATED)
def test_simulated_scenarios_are_2km_10m_and_plausible(name):
    rm = get_scenario(name).radio_map()
    assert rm.shape == (201, 201) and rm.cell_size_m == 10.0
    stats = rm.stats()
    assert 0.1 < stats["mean_outage"] < 0.5
    s = get_scenario(name)
    assert rm.contains(np.array([s.launch_area.x_min_m, s.launch_area.y_min_m]))
    assert rm.contains(np.array([s.target_area.x_max_m, s.target_area.y_max_m]))


def test_simulated_scenarios_are_distinct_as_the_paper_describes():
    maps = {n: get_scenario(n).radio_map() for n in SIMULATED}
    for a in SIMULATED:
        for b in SIMULATED:
            if a < b:
                assert np.abs(maps[a].outage - maps[b].outage).mean() > 0.1
    heights = {n: maps[n].building_height_m for n in SIMULATED}
    built = {n: (h > 0).mean() for n, h in heights.items()}
    assert heights["env1"].max() < heights["base"].max()  # lower ...
    assert built["env1"] > built["base"]  # ... but more densely packed buildings
    assert heights["env2"].max() <= 25.0  # low-rise residential
    assert SCENARIOS["env2"].simulated.sites != SCENARIOS["base"].simulated.sites
    dist = {
        n: np.hypot(
            SCENARIOS[n].target_area.x_min_m - SCENARIOS[n].launch_area.x_max_m,
            SCENARIOS[n].target_area.y_min_m - SCENARIOS[n].launch_area.y_max_m,
        )
        for n in SIMULATED
    }
    assert dist["env2"] < dist["base"]  # the target area is closer


def test_scenario_maps_are_reproducible_from_the_seed():
    from uavoran.radio.simulated import simulate_radiomap

    s = get_scenario("env1")
    fresh = simulate_radiomap(s.simulated, s.seed, name="env1")
    np.testing.assert_array_equal(fresh.outage, s.radio_map().outage)


def test_a_name_from_the_network_is_never_a_file():
    from uavoran.env.scenarios import get_named_scenario

    assert get_named_scenario("gen-3").name == "gen-3"
    with pytest.raises(UserError, match="command line only"):
        get_named_scenario("city.toml")
