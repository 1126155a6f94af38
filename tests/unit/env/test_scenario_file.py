"""Scenario files: a TOML city (radio map, launch and target areas, S_max) wherever a scenario
name goes, checked up front with one clear error line naming the field."""

import contextlib
import io
import json
import logging
from pathlib import Path

import numpy as np
import pytest

from uavoran.cli import main
from uavoran.env.config import EnvConfig
from uavoran.env.core import TrajectoryCore
from uavoran.env.scenario_file import load_scenario_file
from uavoran.env.scenarios import get_scenario
from uavoran.errors import UserError
from uavoran.radio.map_error import MapError
from uavoran.radio.radiomap import RadioMap

CELL_M, N, ALTITUDE_M = 10.0, 60, 50.0

LAUNCH = "x_min_m = 20.0\nx_max_m = 120.0\ny_min_m = 20.0\ny_max_m = 120.0\n"
TARGET = "x_min_m = 450.0\nx_max_m = 580.0\ny_min_m = 450.0\ny_max_m = 580.0\n"


def city_map() -> RadioMap:
    """600 x 600 m at 10 m: a wall of outage across the middle with a gap, and a block of
    no-fly cells (roofs above the 50 m altitude) in the launch area."""
    outage = np.full((N, N), 0.05)
    outage[28:32, :] = 0.9
    outage[28:32, 40:45] = 0.1  # the gap
    sinr = 10.0 * (1.0 - outage)
    roofs = np.zeros((N, N))
    roofs[4:7, 4:7] = 80.0  # no-fly, inside the launch area
    roofs[50:53, 10:13] = 80.0
    return RadioMap(
        sinr, outage, CELL_M, altitude_m=ALTITUDE_M, name="testcity", building_height_m=roofs
    )


def write_toml(folder: Path, body: str, stem: str = "city") -> Path:
    path = folder / f"{stem}.toml"
    path.write_text(body)
    return path


def good_body(map_ref: str = "city.npz", **replace: str) -> str:
    parts = {
        "head": 'name = "testcity"\ndescription = "a city nobody here has seen"\n',
        "radio_map": f"radio_map = {json.dumps(map_ref)}\n",
        "max_steps": "max_steps = 150\n",
        "launch": f"[launch_area]\n{LAUNCH}",
        "target": f"[target_area]\n{TARGET}",
    }
    parts.update(replace)
    top = parts["head"] + parts["radio_map"] + parts["max_steps"]
    return top + parts["launch"] + parts["target"]


@pytest.fixture
def city(tmp_path) -> Path:
    city_map().save(tmp_path / "city.npz")
    return write_toml(tmp_path, good_body())


def test_loads_the_file_and_its_map(city, tmp_path):
    s = load_scenario_file(city)
    assert (s.name, s.description, s.max_steps) == ("testcity", "a city nobody here has seen", 150)
    assert (s.launch_area.x_min_m, s.target_area.y_max_m) == (20.0, 580.0)
    assert s.source == "file" and s.scenario_file == str(city.resolve())
    rm = s.radio_map()
    assert rm.shape == (N, N) and rm.nofly.sum() == 18
    assert get_scenario(str(city)) is s  # cached by resolved path
    assert s.to_dict()["size_m"] == [600.0, 600.0]


def test_name_defaults_to_the_stem_and_absolute_map_paths_work(tmp_path):
    city_map().save(tmp_path / "maps" / "m.npz")
    body = good_body(str(tmp_path / "maps" / "m.npz"), head="")
    (tmp_path / "sub").mkdir()
    s = get_scenario(str(write_toml(tmp_path / "sub", body, stem="new town")))
    assert s.name == "new-town" and s.description.startswith("scenario file")


def test_the_core_starts_episodes_in_the_launch_area(city):
    core = TrajectoryCore(EnvConfig(scenario=str(city)), 4)
    core.reset(np.random.default_rng(0), np.arange(4))
    assert core.scenario.name == "testcity" and core.max_steps == 150
    assert core.scenario.launch_area.contains(core.pos).all()
    assert core.scenario.target_area.contains(core.target).all()
    assert not core.radio_map.nofly[tuple(core.radio_map.to_cell(core.pos).T)].any()


def test_p2m_files_go_through_the_importer(tmp_path, monkeypatch):
    monkeypatch.setenv("UAVORAN_CACHE_DIR", str(tmp_path / "cache"))
    pts = [(i * 4 + j + 1, 2.5 + 5 * j, 2.5 + 5 * i) for i in range(3) for j in range(4)]
    for tx, level in ((1, -60.0), (2, -70.0)):
        lines = ["# Wireless InSite receiver set", "# <Receiver> X Y Z Distance Power Phase"]
        lines += [f"{rid} {x:g} {y:g} 80 100 {level + (rid % 3):.4e} 0" for rid, x, y in pts]
        (tmp_path / f"city_tx{tx}.p2m").write_text("\n".join(lines) + "\n")
    body = (
        'radio_map = ["city_tx1.p2m", "city_tx2.p2m"]\nmax_steps = 20\n'
        '[p2m]\nnoise_dbm = "none"\narea_m = [40.0, 30.0]\n'
        "[launch_area]\nx_min_m = 0.0\nx_max_m = 10.0\ny_min_m = 0.0\ny_max_m = 10.0\n"
        "[target_area]\nx_min_m = 30.0\nx_max_m = 40.0\ny_min_m = 20.0\ny_max_m = 30.0\n"
    )
    s = get_scenario(str(write_toml(tmp_path, body, stem="insite")))
    rm = s.radio_map()
    assert s.name == "insite" and rm.size_m == pytest.approx((40.0, 30.0))
    assert rm.altitude_m == 80.0 and rm.meta["source"] == "wireless-insite-p2m"
    assert list((tmp_path / "cache" / "radiomaps").glob("p2m-*.npz"))  # imported once


def test_plan_and_demand_take_a_scenario_file(city, capsys, tmp_path):
    argv = ["plan", "--scenario", str(city), "--start", "95,35", "--target", "505,525"]
    assert main([*argv, "--json"]) == 0
    plan = json.loads(capsys.readouterr().out)
    assert plan["reached"] and plan["steps"] > 50
    users = tmp_path / "users.json"
    users.write_text(json.dumps([[500, 500], [520, 540]]))
    argv = ["demand", "--scenario", str(city), "--users", str(users), "--within", "target-area"]
    assert main([*argv, "--json"]) == 0
    target = json.loads(capsys.readouterr().out)["target"]
    assert 450 <= target["x_m"] <= 580 and 450 <= target["y_m"] <= 580


SMALL = ["--max-episodes", "16", "--eval-episodes", "10", "--num-envs", "8", "--json"]


class _Records(logging.Handler):
    def __init__(self) -> None:
        super().__init__(logging.WARNING)
        self.messages: list[str] = []

    def emit(self, record: logging.LogRecord) -> None:
        self.messages.append(record.getMessage())


@pytest.fixture(scope="module")
def trained(tmp_path_factory) -> tuple[Path, Path, dict, list[str]]:
    """One tiny training run in a scenario file: the file, the model, the summary printed and
    the warnings logged."""
    folder = tmp_path_factory.mktemp("trained")
    city_map().save(folder / "city.npz")
    city = write_toml(folder, good_body())
    records = _Records()
    logging.getLogger().addHandler(records)
    out, err = io.StringIO(), io.StringIO()
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            rc = main(["train", "--scenario", str(city), *SMALL, "--out", str(folder / "run")])
    finally:
        logging.getLogger().removeHandler(records)
    assert rc == 0, err.getvalue()
    summary = json.loads(out.getvalue())
    return city, folder / "run" / "model.safetensors", summary, records.messages


@pytest.mark.slow
def test_train_in_a_scenario_file(trained):
    city, model, summary, warnings = trained
    assert model.is_file() and summary["episodes"] >= 16
    assert summary["model_id"].startswith("testcity-") and "/" not in summary["model_id"]
    assert summary["scenario"] == str(city.resolve())
    # the trainer scores snapshots in a spawned child, which found the city from the path
    assert not [w for w in warnings if "evaluating in the training process" in w], warnings


@pytest.mark.slow
def test_evaluate_and_transfer_in_a_scenario_file(trained, capsys, tmp_path):
    city, model, summary, _ = trained
    assert main(["evaluate", str(model), "--episodes", "3", "--json"]) == 0  # its own city
    assert json.loads(capsys.readouterr().out)["episodes"] == 3
    assert main(["evaluate", str(model), "--scenario", str(city), "--episodes", "3"]) == 0
    capsys.readouterr()
    tr = ["transfer", "--from", str(model), "--scenario", str(city), "--out", str(tmp_path)]
    assert main([*tr, *SMALL]) == 0
    transferred = json.loads(capsys.readouterr().out)
    assert transferred["model_id"].startswith("testcity-")
    assert transferred["parent"] == summary["model_id"]


def test_new_model_id_uses_the_scenario_name_not_the_path(city):
    import torch

    from uavoran.model.checkpoint import new_model_id

    model_id = new_model_id(str(city), {"w": torch.zeros(2)})
    assert model_id.startswith("testcity-") and "/" not in model_id and ".toml" not in model_id


AREA = "[{key}]\nx_min_m = {a}\nx_max_m = {b}\ny_min_m = {c}\ny_max_m = {d}\n"


def _area(key: str, a: float, b: float, c: float, d: float) -> str:
    return AREA.format(key=key, a=a, b=b, c=c, d=d)


BAD = {
    "missing map": (good_body("nowhere.npz"), "radio_map"),
    "map not a list of paths": (good_body(radio_map="radio_map = [3]\n"), "radio_map"),
    "map of another format": (good_body("city.png"), "radio_map"),
    "unreadable map": (good_body("garbage.npz"), "radio_map"),
    "no map": (good_body(radio_map=""), "radio_map"),
    "launch area not a rectangle": (
        good_body(launch=_area("launch_area", 120, 20, 20, 120)),
        "launch_area",
    ),
    "launch area outside the map": (
        good_body(launch=_area("launch_area", -50, 100, 20, 120)),
        "launch_area",
    ),
    "target area outside the map": (
        good_body(target=_area("target_area", 450, 700, 450, 580)),
        "target_area",
    ),
    "launch area all no-fly": (
        good_body(launch=_area("launch_area", 41, 69, 41, 69)),
        "launch_area",
    ),
    "target area all no-fly": (
        good_body(target=_area("target_area", 101, 129, 501, 529)),
        "target_area",
    ),
    "target area between cell centres": (
        good_body(target=_area("target_area", 501, 504, 501, 504)),
        "target_area",
    ),
    "launch area not a table": (good_body(launch="launch_area = 3\n"), "launch_area"),
    "launch area missing": (good_body(launch=""), "launch_area"),
    "area corner not a number": (
        good_body(target=_area("target_area", 450, '"far"', 450, 580)),
        "target_area.x_max_m",
    ),
    "unknown key in an area": (good_body(target=f"[target_area]\n{TARGET}z_m = 3\n"), "z_m"),
    "max_steps zero": (good_body(max_steps="max_steps = 0\n"), "max_steps"),
    "max_steps negative": (good_body(max_steps="max_steps = -5\n"), "max_steps"),
    "max_steps not an int": (good_body(max_steps="max_steps = 1.5\n"), "max_steps"),
    "max_steps missing": (good_body(max_steps=""), "max_steps"),
    "unknown key": (good_body(max_steps="max_steps = 150\ncolour = 'red'\n"), "colour"),
    "name with a slash": (good_body(head='name = "a/b"\n'), "name"),
    "a built-in name": (good_body(head='name = "munich"\n'), "name"),
    "p2m options for a .npz map": (good_body() + "[p2m]\nnoise_dbm = -90.0\n", "p2m"),
    "not TOML": ("radio_map = \n", "not valid TOML"),
    "map error not a table": (good_body(max_steps="max_steps = 150\nmap_error = 3\n"), "map_error"),
    "map error negative": (good_body() + "[map_error]\ndb = -1.0\n", "map_error: db must be"),
    "map error corr zero": (good_body() + "[map_error]\ncorr_m = 0\n", "map_error: corr_m"),
    "map error seed not an int": (good_body() + "[map_error]\nseed = 1.5\n", "map_error: seed"),
    "map error unknown key": (good_body() + "[map_error]\nsigma = 3.0\n", "sigma"),
}


@pytest.mark.parametrize("case", list(BAD))
def test_a_bad_file_is_one_error_line_naming_the_field(case, tmp_path, capsys):
    body, field = BAD[case]
    city_map().save(tmp_path / "city.npz")
    (tmp_path / "garbage.npz").write_bytes(b"not a zip file")
    (tmp_path / "city.png").write_bytes(b"\x89PNG")
    path = write_toml(tmp_path, body)
    argv = ["plan", "--scenario", str(path), "--start", "95,35", "--target", "505,525"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: scenario file ") and err.count("\n") == 1, err
    assert field in err and "Traceback" not in err, err
    with pytest.raises(UserError, match=field):
        load_scenario_file(path)


def test_a_files_map_error_is_the_scenarios_and_an_env_setting_wins(tmp_path, capsys):
    city_map().save(tmp_path / "city.npz")
    body = good_body() + "[map_error]\ndb = 8\ncorr_m = 40.0\nseed = 2\n"
    path = write_toml(tmp_path, body, stem="erred")
    assert load_scenario_file(path).map_error == MapError(8.0, 40.0, 2)
    core = TrajectoryCore(EnvConfig(scenario=str(path)), 1)
    assert core.map_errors == [MapError(8.0, 40.0, 2)] and core.has_map_error
    assert core.true_maps[0].meta["map_error"] == {"db": 8.0, "corr_m": 40.0, "seed": 2}
    assert not TrajectoryCore(EnvConfig(scenario=str(path), map_error_db=0.0), 1).has_map_error
    argv = ["plan", "--scenario", str(path), "--start", "95,35", "--target", "505,525", "--json"]
    assert main(argv) == 0
    assert json.loads(capsys.readouterr().out)["map_error"] == {
        "db": 8.0,
        "corr_m": 40.0,
        "seed": 2,
    }
    assert main([*argv, "--map-error-db", "0"]) == 0
    assert "true_map" not in json.loads(capsys.readouterr().out)


def test_a_missing_scenario_file_is_refused(tmp_path, capsys):
    argv = ["plan", "--scenario", str(tmp_path / "gone.toml"), "--start", "1,1", "--target", "2,2"]
    assert main(argv) == 2
    assert "gone.toml not found" in capsys.readouterr().err


@pytest.fixture(scope="module")
def parent(tmp_path_factory) -> Path:
    """A model trained (one episode, evaluated in this process) in a scenario file."""
    folder = tmp_path_factory.mktemp("parent")
    city_map().save(folder / "city.npz")
    city = write_toml(folder, good_body())
    one = ["--max-episodes", "1", "--eval-episodes", "2", "--num-envs", "2"]
    argv = ["train", "--scenario", str(city), *one, "--no-eval-in-background", "--json"]
    with contextlib.redirect_stdout(io.StringIO()):
        assert main([*argv, "--out", str(folder / "run")]) == 0
    return folder / "run" / "model.safetensors"


@pytest.mark.parametrize("command", ["train", "transfer", "evaluate", "demand", "plot"])
def test_every_command_refuses_a_bad_file_before_any_work(command, parent, tmp_path, capsys):
    model = parent  # a real parent, so that the file is what fails
    city_map().save(tmp_path / "city.npz")
    bad = write_toml(tmp_path, good_body(max_steps="max_steps = 0\n"), stem="bad")
    out = tmp_path / "out"
    argv = {
        "train": ["train", "--scenario", str(bad), "--out", str(out)],
        "transfer": ["transfer", "--from", str(model), "--scenario", str(bad), "--out", str(out)],
        "evaluate": ["evaluate", str(model), "--scenario", str(bad), "--episodes", "2"],
        "demand": ["demand", "--scenario", str(bad), "--users", str(tmp_path / "u.json")],
        "plot": ["radiomap", "plot", str(bad), "--out", str(out / "x.png")],
    }[command]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: scenario file ") and "max_steps" in err
    assert not out.exists()


def test_a_chain_refuses_scenario_files(city, capsys, tmp_path):
    argv = ["transfer", "--chain", f"base,{city}", "--out", str(tmp_path / "c")]
    assert main(argv) == 2
    assert "--chain takes scenario names" in capsys.readouterr().err
