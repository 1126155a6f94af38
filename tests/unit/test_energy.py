"""Energy meters: the estimate, state handling, reading arithmetic, RAPL on a fake sysfs tree,
NVML on the real GPU where one exists (and its power-integration path on a fake NVML)."""

import glob
import itertools
import json
import logging
import os
import time
from pathlib import Path

import pynvml
import pytest
from pyJoules.device import rapl_device

from uavoran.energy import (
    CPU_WATTS_ENV,
    DEFAULT_CPU_WATTS_PER_CORE,
    CompositeMeter,
    CpuTimeEstimateMeter,
    EnergyMeter,
    EnergyReading,
    MeterUnavailableError,
    NvmlGpuMeter,
    RaplMeter,
    make_meter,
)
from uavoran.errors import UserError


def _rapl_readable() -> bool:
    """What this machine really has: readable RAPL package counters."""
    paths = glob.glob("/sys/class/powercap/intel-rapl/intel-rapl:*/energy_uj")
    try:
        return bool(paths) and all(Path(p).read_text().strip() for p in paths)
    except OSError:
        return False


def _nvml_works() -> bool:
    try:
        pynvml.nvmlInit()
    except pynvml.NVMLError:
        return False
    try:
        return pynvml.nvmlDeviceGetCount() > 0
    finally:
        pynvml.nvmlShutdown()


RAPL = _rapl_readable()
NVML = _nvml_works()


def _busy(cpu_s: float) -> None:
    """Spin until this process has used ``cpu_s`` more CPU seconds (robust to a loaded host)."""
    end = time.process_time() + cpu_s
    x = 0
    while time.process_time() < end:
        x += 1


class _FixedMeter(EnergyMeter):
    """A meter whose component grows by a fixed amount per read (stands in for hardware)."""

    def __init__(self, key: str, step_j: float, measured: bool = True) -> None:
        super().__init__()
        self._key, self._step_j, self._measured, self._total_j = key, step_j, measured, 0.0
        self.ended = False

    @property
    def method(self) -> str:
        return f"measured: fixed {self._key}"

    @property
    def measured(self) -> bool:
        return self._measured

    def _begin(self) -> None:
        self._total_j = 0.0

    def _components_j(self) -> dict[str, float]:
        self._total_j += self._step_j
        return {self._key: self._total_j}

    def _end(self) -> None:
        self.ended = True


# -- the estimate ------------------------------------------------------------------------------


def test_estimate_grows_with_cpu_work_as_cpu_time_times_watts():
    # the meter's own clock (process + waited-for children), read right around its start and
    # read: other threads of the test process (earlier tests' services) may run meanwhile
    cpu0_s = CpuTimeEstimateMeter.cpu_time_s()
    meter = CpuTimeEstimateMeter(watts_per_core=12.0).start()
    _busy(0.25)
    reading = meter.read()
    cpu_s = CpuTimeEstimateMeter.cpu_time_s() - cpu0_s
    assert cpu_s > 0.1
    assert reading.energy_j > 0
    assert reading.energy_j == pytest.approx(cpu_s * 12.0, rel=0.05, abs=0.05)
    assert reading.components_j.keys() == {"cpu_estimate"}
    assert reading.measured is False
    assert reading.method.startswith("estimate:")
    assert "12 W per busy core" in reading.method and "no hardware counter" in reading.method
    # 0.25 CPU-seconds of this process (all its threads) take at least 0.25 / cores of wall time
    assert reading.duration_s >= 0.9 * 0.25 / (os.cpu_count() or 1)


def test_watts_per_core_from_argument_env_or_default(monkeypatch):
    monkeypatch.delenv(CPU_WATTS_ENV, raising=False)
    assert CpuTimeEstimateMeter().watts_per_core == DEFAULT_CPU_WATTS_PER_CORE == 10.0
    monkeypatch.setenv(CPU_WATTS_ENV, "7.5")
    assert CpuTimeEstimateMeter().watts_per_core == 7.5
    assert "7.5 W" in CpuTimeEstimateMeter().method
    assert CpuTimeEstimateMeter(3.0).watts_per_core == 3.0
    for bad in ("abc", "0", "-2", "nan", "inf"):
        monkeypatch.setenv(CPU_WATTS_ENV, bad)
        with pytest.raises(UserError, match=CPU_WATTS_ENV):
            CpuTimeEstimateMeter()
    with pytest.raises(UserError, match="watts_per_core"):
        CpuTimeEstimateMeter(0.0)


# -- meter state -------------------------------------------------------------------------------


def test_read_is_monotone_and_stop_freezes():
    meter = CpuTimeEstimateMeter()
    with pytest.raises(RuntimeError, match="before start"):
        meter.read()
    meter.start()
    with pytest.raises(RuntimeError, match="already started"):
        meter.start()
    readings = []
    for _ in range(5):
        _busy(0.01)
        readings.append(meter.read())
    for a, b in itertools.pairwise(readings):
        assert b.energy_j >= a.energy_j and b.duration_s >= a.duration_s
    final = meter.stop()
    assert final.energy_j >= readings[-1].energy_j
    _busy(0.05)
    assert meter.read() == final
    assert meter.stop() == final


def test_context_manager_starts_and_stops():
    with CpuTimeEstimateMeter() as meter:
        _busy(0.02)
    final = meter.read()
    _busy(0.02)
    assert meter.read() == final and final.energy_j > 0


# -- readings ----------------------------------------------------------------------------------


def test_reading_difference_sum_and_dict():
    a = EnergyReading(3.0, {"cpu_package": 2.0, "dram": 1.0}, 10.0, "measured: x", True)
    b = EnergyReading(10.0, {"cpu_package": 7.0, "dram": 3.0}, 25.0, "measured: x", True)
    d = b - a
    assert d.energy_j == 7.0 and d.components_j == {"cpu_package": 5.0, "dram": 2.0}
    assert d.duration_s == 15.0 and d.measured and d.method == "measured: x"
    assert (a + d) == b
    assert d.energy_wh == pytest.approx(7.0 / 3600)
    assert d.mean_power_w == pytest.approx(7.0 / 15.0)
    with pytest.raises(ValueError, match="wrong way round"):
        _ = a - b
    other = EnergyReading(3.0, {"cpu_estimate": 3.0}, 10.0, "estimate: y", False)
    with pytest.raises(ValueError, match="different meters"):
        _ = b - other
    with pytest.raises(TypeError):
        _ = b - 1.0
    doc = json.loads(json.dumps(d.to_dict()))
    assert doc == {
        "energy_j": 7.0,
        "energy_wh": pytest.approx(7.0 / 3600),
        "components_j": {"cpu_package": 5.0, "dram": 2.0},
        "duration_s": 15.0,
        "method": "measured: x",
        "measured": True,
    }


def test_reading_rejects_inconsistent_values():
    with pytest.raises(ValueError, match="sum of components"):
        EnergyReading(5.0, {"gpu": 4.0}, 1.0, "measured: x", True)
    with pytest.raises(ValueError, match=">= 0"):
        EnergyReading(1.0, {"gpu": 1.0}, -1.0, "measured: x", True)
    src = {"gpu": 1.0}
    r = EnergyReading(1.0, src, 1.0, "measured: x", True)
    src["gpu"] = 99.0
    assert r.components_j == {"gpu": 1.0}
    assert hash(r) == hash(EnergyReading(1.0, {"gpu": 1.0}, 1.0, "measured: x", True))


def test_per_episode_differences_of_a_live_meter_add_up():
    meter = CpuTimeEstimateMeter().start()
    previous = meter.read()
    episodes = []
    for _ in range(3):
        _busy(0.01)
        now = meter.read()
        episodes.append(now - previous)
        previous = now
    total = meter.stop()
    assert all(e.energy_j >= 0 for e in episodes)
    assert sum(e.energy_j for e in episodes) <= total.energy_j


# -- composite ---------------------------------------------------------------------------------


def test_composite_sums_parts_and_is_measured_only_if_all_parts_are():
    gpu = _FixedMeter("gpu", 2.0)
    meter = CompositeMeter([CpuTimeEstimateMeter(), gpu]).start()
    _busy(0.02)
    r = meter.read()
    assert r.components_j.keys() == {"cpu_estimate", "gpu"}
    assert r.energy_j == pytest.approx(r.components_j["cpu_estimate"] + r.components_j["gpu"])
    assert r.measured is False
    assert r.method.startswith("estimate:") and "+ measured: fixed gpu" in r.method
    meter.stop()
    assert gpu.ended
    both = CompositeMeter([_FixedMeter("cpu_package", 1.0), _FixedMeter("gpu", 1.0)]).start()
    assert both.read().measured is True
    clash = CompositeMeter([_FixedMeter("gpu", 1.0), _FixedMeter("gpu", 1.0)]).start()
    with pytest.raises(ValueError, match="overlap"):
        clash.read()


# -- make_meter on this machine ----------------------------------------------------------------


def test_auto_meter_reports_what_this_machine_has(caplog):
    with caplog.at_level(logging.INFO, logger="uavoran.energy"):
        meter = make_meter("auto")
    with meter:
        _busy(0.05)
    r = meter.read()
    assert ("cpu_package" in r.components_j) is RAPL
    assert ("cpu_estimate" in r.components_j) is not RAPL
    assert ("gpu" in r.components_j) is NVML
    assert r.measured is RAPL
    if not RAPL:
        assert r.method.startswith("estimate:")
        assert "falling back to the CPU-time estimate" in caplog.text
    assert "energy meter: " + r.method in caplog.text


def test_rapl_kind_errors_clearly_without_rapl_and_estimate_is_forced():
    if RAPL:
        assert make_meter("rapl", gpu=False).measured
    else:
        with pytest.raises(MeterUnavailableError, match="RAPL"):
            make_meter("rapl")
    forced = make_meter("estimate", cpu_watts_per_core=5.0, gpu=False)
    assert isinstance(forced, CpuTimeEstimateMeter) and forced.watts_per_core == 5.0
    with pytest.raises(UserError, match="unknown energy meter kind"):
        make_meter("joulemeter")  # type: ignore[arg-type]


# -- RAPL through pyJoules on a fake powercap tree ---------------------------------------------


def _fake_rapl(root: Path, package_uj: int, dram_uj: int, max_uj: int = 1000) -> Path:
    pkg = root / "intel-rapl" / "intel-rapl:0"
    dram = pkg / "intel-rapl:0:0"
    dram.mkdir(parents=True, exist_ok=True)
    for zone, name, value in ((pkg, "package-0", package_uj), (dram, "dram", dram_uj)):
        (zone / "name").write_text(name + "\n")
        (zone / "energy_uj").write_text(f"{value}\n")
        (zone / "max_energy_range_uj").write_text(f"{max_uj}\n")
    return pkg


def test_rapl_meter_reads_pyjoules_counters_and_corrects_wrap_around(tmp_path, monkeypatch):
    monkeypatch.setattr(rapl_device, "RAPL_API_DIR", str(tmp_path / "intel-rapl"))
    pkg = _fake_rapl(tmp_path, package_uj=900, dram_uj=100)
    meter = RaplMeter(poll_interval_s=3600.0)
    assert meter.measured and "package+DRAM" in meter.method and "pyJoules" in meter.method
    meter.start()
    _fake_rapl(tmp_path, package_uj=950, dram_uj=150)
    r1 = meter.read()
    assert r1.components_j == pytest.approx({"cpu_package": 50e-6, "dram": 50e-6})
    # the package counter wraps at 1000 uJ: 950 -> 1000 -> 0 -> 30 is 80 uJ
    (pkg / "energy_uj").write_text("30\n")
    r2 = meter.stop()
    assert r2.components_j["cpu_package"] == pytest.approx(130e-6)
    assert r2.energy_j == pytest.approx(180e-6) and r2.measured
    assert (r2 - r1).components_j["cpu_package"] == pytest.approx(80e-6)


def test_rapl_meter_unavailable_when_absent_or_unreadable(tmp_path, monkeypatch):
    monkeypatch.setattr(rapl_device, "RAPL_API_DIR", str(tmp_path / "intel-rapl"))
    with pytest.raises(MeterUnavailableError, match="not available"):
        RaplMeter()
    pkg = _fake_rapl(tmp_path, package_uj=1, dram_uj=1)
    (pkg / "energy_uj").unlink()
    (pkg / "energy_uj").mkdir()  # unreadable even for root
    with pytest.raises(MeterUnavailableError, match="not readable"):
        RaplMeter()


# -- NVML --------------------------------------------------------------------------------------


@pytest.mark.skipif(not NVML, reason="no NVIDIA GPU (pynvml init fails)")
def test_nvml_meter_on_the_real_gpu():
    meter = NvmlGpuMeter().start()
    time.sleep(0.15)
    r1 = meter.read()
    r2 = meter.stop()
    assert r1.components_j.keys() == {"gpu"} and r1.measured
    assert r1.method.startswith("measured: NVML")
    assert 0 <= r1.energy_j <= r2.energy_j
    assert meter.read() == r2


def test_nvml_meter_unavailable_without_nvml(monkeypatch):
    def fail() -> None:
        raise pynvml.NVMLError(pynvml.NVML_ERROR_LIBRARY_NOT_FOUND)

    monkeypatch.setattr(pynvml, "nvmlInit", fail)
    with pytest.raises(MeterUnavailableError, match="NVML not available"):
        NvmlGpuMeter()


def test_nvml_power_integration_on_a_gpu_without_energy_counter(monkeypatch):
    """Fake NVML (a hardware edge): one GPU, no energy counter, a constant 50 W sensor."""

    def not_supported(handle: object) -> int:
        raise pynvml.NVMLError(pynvml.NVML_ERROR_NOT_SUPPORTED)

    for name, fn in {
        "nvmlInit": lambda: None,
        "nvmlShutdown": lambda: None,
        "nvmlDeviceGetCount": lambda: 1,
        "nvmlDeviceGetHandleByIndex": lambda i: f"gpu{i}",
        "nvmlDeviceGetName": lambda h: "Fake GPU",
        "nvmlDeviceGetTotalEnergyConsumption": not_supported,
        "nvmlDeviceGetPowerUsage": lambda h: 50_000,
    }.items():
        monkeypatch.setattr(pynvml, name, fn)
    meter = NvmlGpuMeter(sample_hz=50.0)
    assert "board power integrated at 50 Hz" in meter.method and meter.measured
    meter.start()
    time.sleep(0.15)
    r = meter.stop()
    assert r.energy_j == pytest.approx(50.0 * r.duration_s, rel=0.05)
