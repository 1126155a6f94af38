"""The dashboard as a person uses it, in a real browser: headless Chromium (Debian's
``chromium``, driven through ``chromedriver`` by Selenium) opens the rApp's page on a running
system (the launcher's embedded router, SDL, xApp, rApp and one UAV, a tiny bootstrap
training), sees the bootstrap training's progress while it runs and its model in the
registry, starts a mission from the form, watches the UAV's trail grow from the live
telemetry stream (the missions table counting the same steps as the UAV's line), and finds
the mission ended (completed, or not reached), the fine-tuned model's lineage, the training
curves and the fine-tune beside its from-scratch reference on screen; a page opened after the
flight describes the UAV from the mission's record; a narrow window shows the whole missions
table; a mission that did not reach its target is shown in red.

Skipped when Chromium is not installed, unless UAVORAN_REQUIRE_BROWSER is set (CI sets it):
then a missing browser fails."""

from __future__ import annotations

import importlib.util
import os
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from services.launcher import System, SystemConfig

CHROMIUM = Path("/usr/bin/chromium")
CHROMEDRIVER = Path("/usr/bin/chromedriver")
CHROMIUM_FLAGS = (
    "--headless=new",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--window-size=1500,1500",
)
"""What Chromium needs on a machine without a screen or a network beyond loopback."""
BOOTSTRAP_S = 300.0
"""Bound for the small bootstrap training of ``base`` on a busy 2-core machine [s]."""
BOOTSTRAP_EPISODES = 320
"""Long enough (several seconds) for the page to show the training while it runs."""
STEP_INTERVAL_MS = 15
"""Wall time of a flight step: the page sees the UAV in flight."""
MISSION_S = 600.0
"""Bound for the mission: fine-tune 16 episodes, upload, fly [s]."""

pytestmark = pytest.mark.browser


def _require_browser() -> None:
    """Skip without Chromium and Selenium, or fail if UAVORAN_REQUIRE_BROWSER is set."""
    missing = [str(p) for p in (CHROMIUM, CHROMEDRIVER) if not p.exists()]
    if importlib.util.find_spec("selenium") is None:
        missing.append("the selenium package (the [dev] extra)")
    if not missing:
        return
    reason = f"browser test needs {', '.join(missing)} (apt-get install chromium chromium-driver)"
    if os.environ.get("UAVORAN_REQUIRE_BROWSER"):
        pytest.fail(reason)
    pytest.skip(reason)


@pytest.fixture
def browser(tmp_path: Path) -> Iterator[object]:
    """A headless Chromium with a fresh profile."""
    _require_browser()
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = str(CHROMIUM)
    for flag in (*CHROMIUM_FLAGS, f"--user-data-dir={tmp_path / 'chromium-profile'}"):
        options.add_argument(flag)
    driver = webdriver.Chrome(service=Service(executable_path=str(CHROMEDRIVER)), options=options)
    try:
        yield driver
    finally:
        driver.quit()


@pytest.fixture
def system(tmp_path: Path) -> Iterator[tuple[System, list[str]]]:
    """The whole system on free ports, one UAV, a tiny bootstrap training; its log lines."""
    lines: list[str] = []
    config = SystemConfig(
        uavs=1,
        data_dir=tmp_path / "data",
        zenoh_port=0,
        rapp_port=0,
        xapp_port=0,
        sdl_port=0,
        bootstrap_root="base",
        bootstrap_episodes=BOOTSTRAP_EPISODES,
        extra_env={"UAVORAN_UAV_STEP_INTERVAL_MS": str(STEP_INTERVAL_MS)},
    )
    with System(config, out=lines.append) as running:
        yield running, lines


TRAIL_POINTS = """return Number(document.querySelector('#uavs li[data-uav="uav-1"]')
    ?.dataset.trailPoints || 0)"""
ENDED_ROWS = """return [...document.querySelectorAll('#missions tbody tr[data-status="completed"],'
    + '#missions tbody tr[data-status="not_reached"]')].map((row) => [row.dataset.uav,
    row.dataset.scenario, row.querySelector('.status').textContent,
    row.querySelector('[data-steps]').textContent, row.dataset.flown])"""
STEPS_IN_FLIGHT = """const row = document.querySelector('#missions tbody tr[data-status="flying"]');
const line = document.querySelector('#uavs li[data-uav="uav-1"]')?.textContent || "";
const step = line.match(/· step (\\d+) ·/);
const steps = row?.querySelector('[data-steps]')?.textContent;
return row && step ? [Number(steps), Number(step[1]), line] : null"""
TRAINING_TEXT = """return document.querySelector('#curve-return text.empty')?.textContent
    || (document.querySelector('#curve-return path') ? "curves" : "")"""
TABLE_FITS = """const panel = document.querySelector(arguments[0]);
const table = panel.querySelector('table');
const energy = table.querySelector('th:last-child').getBoundingClientRect();
const box = panel.getBoundingClientRect();
return [panel.scrollWidth, panel.clientWidth, table.getBoundingClientRect().right, energy.right,
    box.right]"""
STATUS_STYLE = """const s = document.querySelector(
    `#missions tbody tr[data-mission-id="${arguments[0]}"] .status`);
return s ? [s.textContent, getComputedStyle(s).backgroundColor] : null"""
MODEL_ROWS = """return [...document.querySelectorAll('#models tbody tr[data-model-id]')]
    .map((row) => [...row.cells].map((cell) => cell.textContent))"""


def test_dashboard_shows_a_mission_started_from_the_page(browser, system, tmp_path: Path) -> None:
    from selenium.common.exceptions import StaleElementReferenceException, TimeoutException
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import Select, WebDriverWait

    running, lines = system
    driver = browser

    def wait(what: str, condition: Callable[[object], object], timeout_s: float) -> object:
        """``condition``'s first truthy value (elements redrawn meanwhile are asked again)."""
        try:
            return WebDriverWait(
                driver,
                timeout_s,
                poll_frequency=0.25,
                ignored_exceptions=[StaleElementReferenceException],
            ).until(condition)
        except TimeoutException:
            driver.save_screenshot(str(tmp_path / "dashboard-failed.png"))
            pytest.fail(
                f"{what} not on screen after {timeout_s:.0f} s; page text:\n"
                f"{driver.find_element(By.TAG_NAME, 'body').text}\n--- log:\n"
                + "\n".join(lines[-40:])
            )

    def find(css: str) -> list:
        return driver.find_elements(By.CSS_SELECTOR, css)

    def js(script: str) -> object:
        return driver.execute_script(script)

    def js_args(script: str, *args: object) -> object:
        found = driver.execute_script(script, *args)
        return found if found and found[0] != "published" else None

    driver.get(running.rapp_url)
    assert driver.title.startswith("uav-oran")
    wait("the live telemetry stream", lambda d: find('#stream-state[data-state="live"]'), 30)
    # while the bootstrap runs, the curves panel says what it is doing, not "no stored stage"
    seen: list[str] = []
    wait("the bootstrap training", lambda d: seen.append(js(TRAINING_TEXT)) or seen[-1], 60)
    running_text = wait(
        "the bootstrap's progress",
        lambda d: seen.append(js(TRAINING_TEXT)) or ("episode" in seen[-1] and seen[-1]),
        BOOTSTRAP_S,
    )
    assert running_text.startswith("bootstrap training base: stage 1/1, episode "), seen
    assert "no stored stage yet" not in seen, seen
    wait("the bootstrap model", lambda d: js(MODEL_ROWS), BOOTSTRAP_S)
    wait("the bootstrap's curves", lambda d: js(TRAINING_TEXT) == "curves", 60)
    wait("the UAV in the form", lambda d: find('#mission-uav option[value="uav-1"]'), 30)

    Select(find("#mission-uav")[0]).select_by_value("uav-1")
    Select(find("#mission-scenario")[0]).select_by_value("env2")
    episodes = find("#mission-episodes")[0]
    episodes.clear()
    episodes.send_keys("16")
    find("#mission-token")[0].send_keys(running.api_token)
    find("#mission-start")[0].click()
    wait("the mission's acceptance", lambda d: "published" in find("#mission-message")[0].text, 30)

    wait("the UAV's trail", lambda d: js(TRAIL_POINTS) > 1, MISSION_S)
    # in flight, the missions table counts the steps the UAV's line shows
    in_flight = wait("the mission in flight", lambda d: js(STEPS_IN_FLIGHT), MISSION_S)
    table_steps, line_step, _line = in_flight
    assert table_steps == line_step > 0, in_flight
    [cells] = wait("the ended mission", lambda d: js(ENDED_ROWS), MISSION_S)
    assert cells[:2] == ["uav-1", "env2"] and cells[2] in ("completed", "not reached"), cells
    reached = cells[2] == "completed"
    assert cells[4] in ("fine-tune", "parent"), cells  # which model flew: the gate's pick
    steps = int(cells[3])
    assert steps > 0
    assert js(TRAIL_POINTS) == steps + 1
    assert js("return document.querySelector('#map-scenario').value") == "env2"
    # read in one script call: the list item may be redrawn between a find and its .text
    uav_text = """return document.querySelector('#uavs li[data-uav="uav-1"]')?.innerText || ''"""
    uav_row = wait(
        "the UAV's last step", lambda d: f"step {steps} " in js(uav_text) and js(uav_text), 30
    )
    assert "uav-1" in uav_row, uav_row

    # the UAV's fine-tuned model, a child of the base model, with its lineage
    models = wait("the fine-tuned model", lambda d: len(js(MODEL_ROWS)) >= 2 and js(MODEL_ROWS), 60)
    assert models[0][1] == "env2" and models[-1][1] == "base", models
    if cells[4] == "parent":  # the fine-tune failed its promotion gate: stored, marked withheld
        assert models[0][0].endswith(" withheld"), models
    find("#models tbody tr[data-model-id]")[0].click()
    wait("the lineage", lambda d: len(find("#lineage li")) == 2, 10)
    assert "(estimate)" in find("#lineage")[0].text  # no energy counters on this machine

    wait("the training curves", lambda d: find("#curve-return path"), 30)
    # the fine-tune beside training from scratch in env2 to the same gap, or the line saying
    # there is no such reference: never beside the base model's training
    [compared] = wait("the fine-tune's comparison", lambda d: find("#comparisons li"), 30)
    assert "(estimate)" in compared.text and "base" not in compared.text, compared.text
    assert (
        "no from-scratch reference at this quality in env2" in compared.text
        or "from scratch in env2, to the same gap (reference, " in compared.text
    ), compared.text
    # the twin of env2: the flight's measurements, and its gap on the prediction it flew
    twin_note = "return document.querySelector('#twin-note').textContent"
    note = wait(
        "the twin's measurements",
        lambda d: "measurements over" in js(twin_note) and js(twin_note),
        30,
    )
    assert not note.startswith("0 measurements"), note
    assert find("#twin-prediction")[0].get_attribute("src").endswith("/twin/prediction.png")
    width = "return document.querySelector('#twin-measured').naturalWidth"
    wait("the measured coverage", lambda d: js(width) == 201, 30)  # env2: 201 cells across
    wait("the mission's gap", lambda d: find("#twin-gap path"), 30)
    driver.save_screenshot(str(tmp_path / "dashboard.png"))

    # a page opened after the flight describes the UAV from the mission it flew
    driver.refresh()
    wait("the trail after a reload", lambda d: js(TRAIL_POINTS) == steps + 1, 30)
    uav_row = wait(
        "the UAV's line after a reload",
        lambda d: (t := find('#uavs li[data-uav="uav-1"]')[0].text) and "step" in t and t,
        30,
    )
    assert "no telemetry yet" not in uav_row and f"step {steps} " in uav_row, uav_row
    assert ("completed" if reached else "not reached") in uav_row, uav_row

    # a narrow window: the missions table fits its panel, the energy column on screen
    driver.set_window_size(1100, 1400)
    for panel in ("#mission-panel", "#models-panel"):  # the last columns: energy, created
        fit = wait("the narrow layout", lambda d, p=panel: driver.execute_script(TABLE_FITS, p), 10)
        scroll_width, client_width, table_right, last_right, panel_right = fit
        assert scroll_width <= client_width and last_right <= panel_right, (panel, fit)
        assert table_right <= panel_right, (panel, fit)

    # a mission that did not reach its target is red (the UAV says so; none flies it here)
    ghost = running.rapp_url + "/v1/missions"
    import httpx

    from uavoran.wire import keys
    from uavoran.wire.codec import put
    from uavoran.wire.messages import MissionStatus
    from uavoran.wire.session import open_session

    answer = httpx.post(
        ghost, json={"uav_id": "uav-ghost", "scenario": "env2"}, headers=running.auth_headers
    )
    assert answer.status_code == 202, answer.text
    mission_id = answer.json()["mission_id"]
    with open_session(running.settings()) as session:
        put(
            session,
            keys.uav_mission_status("uav-ghost"),
            MissionStatus(
                mission_id=mission_id,
                uav_id="uav-ghost",
                phase=MissionStatus.PHASE_NOT_REACHED,
                detail="not reached: 300 steps",
            ),
        )
        text, color = wait(
            "the not-reached mission", lambda d: js_args(STATUS_STYLE, mission_id), 30
        )
    assert text == "not reached" and color == "rgb(217, 45, 32)", (text, color)
    driver.save_screenshot(str(tmp_path / "dashboard-narrow.png"))

    # the API docs work offline: Swagger UI's script and styles come from the rApp itself
    driver.get(f"{running.rapp_url}/docs")
    operations = wait(
        "the API docs' operations", lambda d: find(".swagger-ui .opblock-summary-path"), 30
    )
    paths = {op.text.replace("\u200b", "") for op in operations}
    assert "/v1/missions" in paths, paths
    assert not [
        entry["name"]
        for entry in js("return performance.getEntriesByType('resource')")
        if not entry["name"].startswith(running.rapp_url)
    ]
