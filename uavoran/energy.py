"""Training-energy meters that say how they got their figures.

Three sources, each labelled in :attr:`EnergyReading.method`:

* :class:`RaplMeter` -- Intel RAPL package and DRAM energy counters (Linux powercap sysfs),
  read through pyJoules, with wrap-around correction. A measurement, but of the whole CPU
  package: every process on the machine is counted.
* :class:`NvmlGpuMeter` -- NVIDIA GPU energy from NVML: the board's total-energy counter where
  the GPU has one (Volta and later), otherwise the board power sensor integrated in a
  background thread. A measurement of the whole board, all processes included.
* :class:`CpuTimeEstimateMeter` -- an **estimate**: CPU time of this process and its children
  times an assumed power per busy core. It is used where RAPL is absent (most VMs and
  containers) and is never reported as a measurement.

:func:`make_meter` picks the best available combination and logs what it chose and why. A
meter measures one interval: ``start()``, any number of ``read()`` (cumulative since start),
``stop()``; or use it as a context manager. Readings subtract, so a trainer takes per-episode
energy as ``meter.read() - previous``.
"""

from __future__ import annotations

import logging
import math
import os
import resource
import threading
import time
from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import pynvml
from pyJoules.device import DeviceFactory
from pyJoules.device.rapl_device import (
    RaplDevice,
    RaplDomain,
    RaplDramDomain,
    RaplPackageDomain,
)
from pyJoules.exception import NoSuchDeviceError

from uavoran.errors import UserError

log = logging.getLogger(__name__)

#: Environment variable overriding the per-core power assumed by the CPU-time estimate.
CPU_WATTS_ENV = "UAVORAN_CPU_WATTS_PER_CORE"
#: Assumed package power of one fully busy core, in watts. Server and desktop parts spend
#: roughly 5-15 W per loaded core (e.g. 280 W TDP / 32 cores ~ 9 W, 65 W / 6 cores ~ 11 W);
#: 10 W is a round figure in that range. It leaves out DRAM, idle/uncore power and other
#: processes, so it is an order-of-magnitude figure, not a measurement.
DEFAULT_CPU_WATTS_PER_CORE = 10.0

_J_PER_WH = 3600.0
_J_PER_UJ = 1e-6
_J_PER_MJ = 1e-3
_W_PER_MW = 1e-3


class MeterUnavailableError(UserError):
    """The requested energy source does not exist or cannot be read on this machine."""


@dataclass(frozen=True)
class EnergyReading:
    """Energy used over an interval, with the method that produced it.

    ``energy_j`` is the sum of ``components_j`` (e.g. ``"cpu_package"``, ``"dram"``,
    ``"gpu"``, ``"cpu_estimate"``). ``measured`` is True only when every component came
    from a hardware counter or sensor. Readings of the same meter subtract
    (``later - earlier``) and add (consecutive intervals).
    """

    energy_j: float
    components_j: dict[str, float] = field(hash=False)
    duration_s: float
    method: str
    measured: bool

    def __post_init__(self) -> None:
        object.__setattr__(
            self, "components_j", {k: float(v) for k, v in self.components_j.items()}
        )
        values = [self.energy_j, self.duration_s, *self.components_j.values()]
        if not all(math.isfinite(v) and v >= 0.0 for v in values):
            raise ValueError(
                f"energy and duration must be finite and >= 0 (a difference taken the wrong "
                f"way round?): energy_j={self.energy_j}, duration_s={self.duration_s}, "
                f"components_j={self.components_j}"
            )
        total_j = sum(self.components_j.values())
        if not math.isclose(self.energy_j, total_j, rel_tol=1e-9, abs_tol=1e-9):
            raise ValueError(f"energy_j={self.energy_j} is not the sum of components ({total_j})")

    @property
    def energy_wh(self) -> float:
        """Energy in watt-hours."""
        return self.energy_j / _J_PER_WH

    @property
    def mean_power_w(self) -> float:
        """Mean power over the interval in watts (0 for an empty interval)."""
        return self.energy_j / self.duration_s if self.duration_s > 0 else 0.0

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (plain floats, strings and bools)."""
        return {
            "energy_j": self.energy_j,
            "energy_wh": self.energy_wh,
            "components_j": dict(self.components_j),
            "duration_s": self.duration_s,
            "method": self.method,
            "measured": self.measured,
        }

    def _combine(self, other: EnergyReading, sign: float) -> EnergyReading:
        if not isinstance(other, EnergyReading):
            return NotImplemented
        if other.method != self.method or other.components_j.keys() != self.components_j.keys():
            raise ValueError(
                f"readings from different meters do not combine: {self.method!r} "
                f"{sorted(self.components_j)} vs {other.method!r} {sorted(other.components_j)}"
            )
        return EnergyReading(
            energy_j=self.energy_j + sign * other.energy_j,
            components_j={
                k: v + sign * other.components_j[k] for k, v in self.components_j.items()
            },
            duration_s=self.duration_s + sign * other.duration_s,
            method=self.method,
            measured=self.measured and other.measured,
        )

    def __sub__(self, other: EnergyReading) -> EnergyReading:
        """Energy between two cumulative readings of one meter: ``later - earlier``."""
        return self._combine(other, -1.0)

    def __add__(self, other: EnergyReading) -> EnergyReading:
        """Energy of two intervals measured by the same method."""
        return self._combine(other, 1.0)


class EnergyMeter(ABC):
    """One-shot meter: ``start()``, ``read()`` any number of times, ``stop()``.

    ``read()`` is cumulative since ``start()`` and does not stop the meter; after ``stop()``
    every ``read()``/``stop()`` returns the final reading. Subclasses provide the baseline
    (``_begin``), the energy per component since then (``_components_j``), and release
    resources in ``_end``.
    """

    def __init__(self) -> None:
        self._t0_s: float | None = None
        self._final: EnergyReading | None = None

    @property
    @abstractmethod
    def method(self) -> str:
        """Human-readable method, starting with ``"measured:"`` or ``"estimate:"``."""

    @property
    @abstractmethod
    def measured(self) -> bool:
        """True only when every component comes from a hardware counter or sensor."""

    @abstractmethod
    def _begin(self) -> None:
        """Take the baseline (and start any sampling thread)."""

    @abstractmethod
    def _components_j(self) -> dict[str, float]:
        """Energy in joules per component since ``_begin``."""

    @abstractmethod
    def _end(self) -> None:
        """Release resources (threads, libraries) after the final reading."""

    def start(self) -> EnergyMeter:
        """Start measuring; returns ``self``. A meter starts once."""
        if self._t0_s is not None:
            raise RuntimeError(f"{type(self).__name__} already started; meters are one-shot")
        self._begin()
        self._t0_s = time.monotonic()
        return self

    def read(self) -> EnergyReading:
        """Cumulative reading since ``start()``; the final one once stopped."""
        if self._final is not None:
            return self._final
        if self._t0_s is None:
            raise RuntimeError(f"{type(self).__name__} read before start()")
        components_j = self._components_j()
        return EnergyReading(
            energy_j=sum(components_j.values()),
            components_j=components_j,
            duration_s=time.monotonic() - self._t0_s,
            method=self.method,
            measured=self.measured,
        )

    def stop(self) -> EnergyReading:
        """Take the final reading, release resources, and return it (idempotent)."""
        if self._final is None:
            reading = self.read()
            self._end()
            self._final = reading
        return self._final

    def __enter__(self) -> EnergyMeter:
        return self.start()

    def __exit__(self, *exc_info: object) -> None:
        self.stop()


class _Poller:
    """Calls ``poll`` every ``interval_s`` in a daemon thread; keeps the first error."""

    def __init__(self, poll: Callable[[], None], interval_s: float, name: str) -> None:
        self._poll = poll
        self._interval_s = interval_s
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self.error: BaseException | None = None

    def _run(self) -> None:
        while not self._stop.wait(self._interval_s):
            try:
                self._poll()
            except Exception as exc:  # surfaced by the meter's next read()
                self.error = exc
                return

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        self._thread.join()

    def raise_if_failed(self) -> None:
        if self.error is not None:
            raise RuntimeError(f"energy sampling thread failed: {self.error!r}") from self.error


class _WrappingCounter:
    """Accumulates a hardware counter that wraps to 0 after ``max_range``.

    A counter that goes backwards is taken to have wrapped once; callers poll often enough
    that it cannot wrap twice between polls.
    """

    def __init__(self, first_raw: float, max_range: float) -> None:
        self._last_raw = first_raw
        self._max_range = max_range
        self.total = 0.0

    def update(self, raw: float) -> None:
        delta = raw - self._last_raw
        if delta < 0:
            delta += self._max_range
        self.total += delta
        self._last_raw = raw


class RaplMeter(EnergyMeter):
    """Intel RAPL package (+ DRAM) energy via pyJoules, corrected for counter wrap-around.

    pyJoules discovers the domains and reads the raw ``energy_uj`` counters; pyJoules does not
    handle wrap-around, so this meter reads each zone's ``max_energy_range_uj`` and polls the
    counters every ``poll_interval_s`` in a background thread (and at every ``read()``) so a
    counter can wrap at most once between polls. Raises :class:`MeterUnavailableError` where
    RAPL is absent (pyJoules' ``NoSuchDeviceError``, as in most VMs) or unreadable (recent
    kernels restrict ``energy_uj`` to root).
    """

    def __init__(self, *, include_dram: bool = True, poll_interval_s: float = 1.0) -> None:
        super().__init__()
        if not poll_interval_s > 0:
            raise ValueError(f"poll_interval_s must be > 0, got {poll_interval_s}")
        try:
            domains = [
                d
                for d in RaplDevice.available_domains()
                if isinstance(d, RaplPackageDomain)
                or (include_dram and isinstance(d, RaplDramDomain))
            ]
        except NoSuchDeviceError:
            raise MeterUnavailableError(
                "Intel RAPL not available: pyJoules found no powercap RAPL interface "
                "(/sys/class/powercap/intel-rapl absent, typical of VMs and containers)"
            ) from None
        if not any(isinstance(d, RaplPackageDomain) for d in domains):
            raise MeterUnavailableError("Intel RAPL not available: no package domain found")
        (self._device,) = DeviceFactory.create_devices(domains)
        self._domains: list[RaplDomain] = list(self._device.get_configured_domains())
        # pyJoules keeps the energy_uj path of each configured domain, in domain order.
        energy_paths: list[str] = self._device._api_file_names
        try:
            self._max_range_uj = [
                float(_read_text(os.path.join(os.path.dirname(p), "max_energy_range_uj")))
                for p in energy_paths
            ]
            self._read_raw_uj()
        except (OSError, ValueError) as exc:
            raise MeterUnavailableError(
                f"Intel RAPL counters not readable ({exc}); energy_uj is root-only on Linux >= 5.10"
            ) from None
        self._poll_interval_s = poll_interval_s
        self._lock = threading.Lock()
        self._counters: list[_WrappingCounter] = []
        self._poller: _Poller | None = None
        n_sockets = len({d.socket for d in self._domains})
        parts = "package+DRAM" if any(isinstance(d, RaplDramDomain) for d in domains) else "package"
        self._method = (
            f"measured: Intel RAPL {parts} energy counters via pyJoules ({n_sockets} socket(s), "
            "whole package incl. other processes, wrap-around corrected)"
        )

    @property
    def method(self) -> str:
        return self._method

    @property
    def measured(self) -> bool:
        return True

    def _read_raw_uj(self) -> list[float]:
        return [float(v) for v in self._device.get_energy()]

    def _poll(self) -> None:
        with self._lock:
            for counter, raw_uj in zip(self._counters, self._read_raw_uj(), strict=True):
                counter.update(raw_uj)

    def _begin(self) -> None:
        self._counters = [
            _WrappingCounter(raw, max_uj)
            for raw, max_uj in zip(self._read_raw_uj(), self._max_range_uj, strict=True)
        ]
        self._poller = _Poller(self._poll, self._poll_interval_s, "rapl-poller")
        self._poller.start()

    def _components_j(self) -> dict[str, float]:
        assert self._poller is not None
        self._poller.raise_if_failed()
        self._poll()
        components_j = {"cpu_package": 0.0}
        for domain, counter in zip(self._domains, self._counters, strict=True):
            key = "dram" if isinstance(domain, RaplDramDomain) else "cpu_package"
            components_j[key] = components_j.get(key, 0.0) + counter.total * _J_PER_UJ
        return components_j

    def _end(self) -> None:
        assert self._poller is not None
        self._poller.stop()


class NvmlGpuMeter(EnergyMeter):
    """Energy of all visible NVIDIA GPUs from NVML (pynvml), component ``"gpu"``.

    Per GPU: the board's total-energy counter (``nvmlDeviceGetTotalEnergyConsumption``, mJ,
    Volta and later) where supported, else the board power sensor
    (``nvmlDeviceGetPowerUsage``, mW) sampled at ``sample_hz`` in a background thread and at
    every ``read()``, each sample held until the next (left Riemann sum). Both are
    measurements of the whole board, other processes included. Raises
    :class:`MeterUnavailableError` when NVML or a GPU is missing.
    """

    def __init__(self, *, sample_hz: float = 10.0) -> None:
        super().__init__()
        if not sample_hz > 0:
            raise ValueError(f"sample_hz must be > 0, got {sample_hz}")
        try:
            pynvml.nvmlInit()
        except pynvml.NVMLError as exc:
            raise MeterUnavailableError(f"NVML not available: {exc}") from None
        try:
            self._counter_handles, self._power_handles, names = _nvml_handles()
        except BaseException:
            pynvml.nvmlShutdown()
            raise
        self._sample_hz = sample_hz
        self._lock = threading.Lock()
        self._counter_start_mj: list[int] = []
        self._power_energy_j = 0.0
        self._last_power_w: list[float] = []
        self._last_sample_s = 0.0
        self._poller: _Poller | None = None
        how = []
        if self._counter_handles:
            how.append(f"total-energy counter on {len(self._counter_handles)} GPU(s)")
        if self._power_handles:
            how.append(
                f"board power integrated at {sample_hz:g} Hz on {len(self._power_handles)} GPU(s)"
            )
        self._method = (
            f"measured: NVML {' + '.join(how)} [{', '.join(names)}] (whole board, all processes)"
        )

    @property
    def method(self) -> str:
        return self._method

    @property
    def measured(self) -> bool:
        return True

    def _sample_power(self) -> None:
        with self._lock:
            now_s = time.monotonic()
            self._power_energy_j += sum(self._last_power_w) * (now_s - self._last_sample_s)
            self._last_power_w = [
                pynvml.nvmlDeviceGetPowerUsage(h) * _W_PER_MW for h in self._power_handles
            ]
            self._last_sample_s = now_s

    def _begin(self) -> None:
        self._counter_start_mj = [
            pynvml.nvmlDeviceGetTotalEnergyConsumption(h) for h in self._counter_handles
        ]
        if self._power_handles:
            self._last_sample_s = time.monotonic()
            self._sample_power()
            self._poller = _Poller(self._sample_power, 1.0 / self._sample_hz, "nvml-power")
            self._poller.start()

    def _components_j(self) -> dict[str, float]:
        counter_j = _J_PER_MJ * sum(
            pynvml.nvmlDeviceGetTotalEnergyConsumption(h) - start_mj
            for h, start_mj in zip(self._counter_handles, self._counter_start_mj, strict=True)
        )
        if self._poller is not None:
            self._poller.raise_if_failed()
            self._sample_power()
        return {"gpu": counter_j + self._power_energy_j}

    def _end(self) -> None:
        if self._poller is not None:
            self._poller.stop()
        pynvml.nvmlShutdown()


def _nvml_handles() -> tuple[list[Any], list[Any], list[str]]:
    """Split visible GPUs into total-energy-counter and power-sensor handles, with names."""
    n_gpus = pynvml.nvmlDeviceGetCount()
    if n_gpus == 0:
        raise MeterUnavailableError("NVML found no GPU")
    counter_handles, power_handles, names = [], [], []
    for index in range(n_gpus):
        handle = pynvml.nvmlDeviceGetHandleByIndex(index)
        names.append(f"{index}: {pynvml.nvmlDeviceGetName(handle)}")
        try:
            pynvml.nvmlDeviceGetTotalEnergyConsumption(handle)
            counter_handles.append(handle)
            continue
        except pynvml.NVMLError:
            pass
        try:
            pynvml.nvmlDeviceGetPowerUsage(handle)
        except pynvml.NVMLError as exc:
            raise MeterUnavailableError(
                f"GPU {names[-1]} reports neither total energy nor power: {exc}"
            ) from None
        power_handles.append(handle)
    return counter_handles, power_handles, names


class CpuTimeEstimateMeter(EnergyMeter):
    """**Estimate**: CPU time of this process and its children x assumed watts per busy core.

    CPU time is user + system time of every thread of this process
    (``time.process_time``) plus that of its terminated, waited-for children
    (``getrusage(RUSAGE_CHILDREN)``). ``watts_per_core`` defaults to the environment variable
    ``UAVORAN_CPU_WATTS_PER_CORE``, else :data:`DEFAULT_CPU_WATTS_PER_CORE`. No hardware
    counter is read; ``measured`` is False. Component ``"cpu_estimate"``.
    """

    def __init__(self, watts_per_core: float | None = None) -> None:
        super().__init__()
        self.watts_per_core = _watts_per_core(watts_per_core)
        self._cpu0_s = 0.0

    @property
    def method(self) -> str:
        return (
            f"estimate: process CPU time (user+sys, incl. children) x {self.watts_per_core:g} W "
            "per busy core (documented assumption), no hardware counter"
        )

    @property
    def measured(self) -> bool:
        return False

    @staticmethod
    def cpu_time_s() -> float:
        """User + system CPU seconds of this process and its waited-for children."""
        children = resource.getrusage(resource.RUSAGE_CHILDREN)
        return time.process_time() + children.ru_utime + children.ru_stime

    def _begin(self) -> None:
        self._cpu0_s = self.cpu_time_s()

    def _components_j(self) -> dict[str, float]:
        return {"cpu_estimate": (self.cpu_time_s() - self._cpu0_s) * self.watts_per_core}

    def _end(self) -> None:
        """Nothing to release: the estimate holds no thread or library."""


class CompositeMeter(EnergyMeter):
    """Sum of meters with disjoint components (e.g. a CPU-side meter and a GPU meter).

    ``measured`` only if every part is; ``method`` joins the parts' methods with ``" + "``.
    """

    def __init__(self, parts: Sequence[EnergyMeter]) -> None:
        super().__init__()
        if not parts:
            raise ValueError("CompositeMeter needs at least one part")
        self.parts = list(parts)
        self._started: list[EnergyMeter] = []

    @property
    def method(self) -> str:
        return " + ".join(part.method for part in self.parts)

    @property
    def measured(self) -> bool:
        return all(part.measured for part in self.parts)

    def _begin(self) -> None:
        try:
            for part in self.parts:
                part.start()
                self._started.append(part)
        except BaseException:
            self._end()
            raise

    def _components_j(self) -> dict[str, float]:
        components_j: dict[str, float] = {}
        for part in self.parts:
            part_j = part.read().components_j
            if clash := components_j.keys() & part_j.keys():
                raise ValueError(f"meters overlap on components {sorted(clash)}")
            components_j.update(part_j)
        return components_j

    def _end(self) -> None:
        for part in self._started:
            part.stop()


def _watts_per_core(watts_per_core: float | None) -> float:
    """The argument, else ``$UAVORAN_CPU_WATTS_PER_CORE``, else the default; checked > 0."""
    source = "argument watts_per_core"
    if watts_per_core is None:
        env = os.environ.get(CPU_WATTS_ENV)
        if env is None:
            return DEFAULT_CPU_WATTS_PER_CORE
        source = f"${CPU_WATTS_ENV}"
        try:
            watts_per_core = float(env)
        except ValueError:
            raise UserError(f"{source} must be a number of watts, got {env!r}") from None
    if not (math.isfinite(watts_per_core) and watts_per_core > 0):
        raise UserError(f"{source} must be a finite power > 0 W, got {watts_per_core}")
    return float(watts_per_core)


def _read_text(path: str) -> str:
    with open(path) as f:
        return f.read()


MeterKind = Literal["auto", "rapl", "estimate"]


def make_meter(
    kind: MeterKind = "auto", *, cpu_watts_per_core: float | None = None, gpu: bool = True
) -> EnergyMeter:
    """The energy meter for training on this machine (not started).

    CPU side: ``"auto"`` uses RAPL if readable, else the CPU-time estimate; ``"rapl"`` requires
    RAPL (:class:`MeterUnavailableError` otherwise); ``"estimate"`` forces the estimate, with
    ``cpu_watts_per_core`` (default ``$UAVORAN_CPU_WATTS_PER_CORE`` or 10 W). GPU side, when
    ``gpu``: NVML on every visible NVIDIA GPU if NVML works, summed with the CPU side.
    The choice and the reasons are logged at INFO.
    """
    if kind not in ("auto", "rapl", "estimate"):
        raise UserError(f"unknown energy meter kind {kind!r}; use 'auto', 'rapl' or 'estimate'")
    cpu: EnergyMeter
    if kind == "estimate":
        cpu = CpuTimeEstimateMeter(cpu_watts_per_core)
        log.info("energy: CPU-time estimate requested")
    elif kind == "rapl":
        cpu = RaplMeter()
    else:
        try:
            cpu = RaplMeter()
        except MeterUnavailableError as exc:
            cpu = CpuTimeEstimateMeter(cpu_watts_per_core)
            log.info("energy: %s; falling back to the CPU-time estimate", exc)
    parts: list[EnergyMeter] = [cpu]
    if gpu:
        try:
            parts.append(NvmlGpuMeter())
        except MeterUnavailableError as exc:
            log.info("energy: no GPU meter (%s)", exc)
    meter = parts[0] if len(parts) == 1 else CompositeMeter(parts)
    log.info("energy meter: %s", meter.method)
    return meter
