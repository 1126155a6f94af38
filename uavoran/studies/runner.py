"""Where a study's trainings run: each one a task on one CPU (torch and numba on one thread),
on Ray (:class:`RayRunner`: a local Ray started for the study, or an existing cluster by
address) or in this process (:class:`LocalRunner`).

A task works in a scratch copy of the study's folder: it receives the files it reads (its
parent's run, and whatever its own run already holds) as bytes, runs the study's function
there, and returns the files of its run as bytes, which the submitting process writes into
the study's folder. So the outputs come home whatever node ran the task, and the same seed
gives the same run on either runner. Runs already in the folder are kept (a study resumes);
a failed task is reported with its seed, city and error and retried once; one progress bar
counts the runs done, running and failed.
"""

from __future__ import annotations

import json
import logging
import os
import tempfile
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

from tqdm import tqdm

from uavoran.cluster import cluster_cpus, one_cpu_task, ray_session

log = logging.getLogger(__name__)

ATTEMPTS = 2
"""Tries per run: a failed task is retried once."""

ERROR_CHARS = 300
"""The longest error line a report gives (Ray's own errors can be paragraphs)."""

Files = dict[str, bytes]
"""Files of a study folder: path relative to it -> contents."""


@dataclass(frozen=True)
class Run:
    """One training of a study.

    Args:
        name: its folder, ``runs/<name>`` in the study's folder (unique in the study).
        seed: its seed, and ``city`` its scenario (for the reports).
        call: a module-level function ``call(study_dir, *args)`` that writes ``runs/<name>``
            under ``study_dir`` (and may read the runs named in ``needs`` there).
        needs: the runs it reads (its parent): it starts once they are done.
        done_files: the files of ``runs/<name>`` whose presence means it is done.
    """

    name: str
    seed: int
    city: str
    call: Callable[..., Any]
    args: tuple[Any, ...] = ()
    needs: tuple[str, ...] = ()
    done_files: tuple[str, ...] = ("summary.json", "model.safetensors")

    def folder(self, out: Path) -> Path:
        """Its folder in the study ``out``."""
        return out / "runs" / self.name

    def is_done(self, out: Path) -> bool:
        """Whether the study ``out`` already holds it."""
        return all((self.folder(out) / f).is_file() for f in self.done_files)

    def label(self) -> str:
        """How reports name it: ``env1-scratch-seed0 (seed 0, city env1)``."""
        return f"{self.name} (seed {self.seed}, city {self.city})"


@dataclass(frozen=True)
class Failure:
    """A run that failed its last try (or whose parent did), and why."""

    run: Run
    error: str
    attempts: int

    def __str__(self) -> str:
        tries = f" after {self.attempts} tries" if self.attempts > 1 else ""
        return f"{self.run.label()} failed{tries}: {self.error}"


class RunsFailed(RuntimeError):
    """Some runs of a study failed; the others are in its folder, and a rerun retries these."""

    def __init__(self, out: Path, failures: list[Failure]):
        self.failures = failures
        lines = [f"{len(failures)} run(s) failed; the finished runs are kept in {out}, and the"]
        lines[0] += " same command again retries the others:"
        super().__init__("\n".join(lines + [f"  {f}" for f in failures]))


def read_files(out: Path, names: list[str]) -> Files:
    """Every file of the runs ``names`` of the study ``out``."""
    files: Files = {}
    for name in names:
        folder = out / "runs" / name
        if folder.is_dir():
            for path in sorted(folder.rglob("*")):
                if path.is_file():
                    files[path.relative_to(out).as_posix()] = path.read_bytes()
    return files


def execute(
    call: Callable[..., Any], args: tuple[Any, ...], inputs: Files, name: str, home: str
) -> Files:
    """The task: ``call(scratch, *args)`` in a scratch study folder holding ``inputs``, on one
    CPU thread; returns the files of ``runs/<name>`` that are new or changed, the scratch
    folder's path in a JSON file (a summary's list of files) replaced by ``home``, the study's
    folder on the submitting machine."""
    from uavoran.agent.threads import use_cpu_threads

    use_cpu_threads(1)
    with tempfile.TemporaryDirectory(prefix="uavoran-run-") as tmp:
        root = Path(tmp)
        for rel, data in inputs.items():
            path = _inside(root, rel)
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_bytes(data)
        call(tmp, *args)
        made = read_files(root, [name])
    scratch, study = (json.dumps(p)[1:-1].encode() for p in (tmp, home))
    for rel, data in made.items():
        if rel.endswith(".json"):
            made[rel] = data.replace(scratch, study)
    return {rel: data for rel, data in made.items() if inputs.get(rel) != data}


def _inside(root: Path, rel: str) -> Path:
    """``root / rel``, refusing a path that leaves ``root``."""
    path = (root / rel).resolve()
    if not path.is_relative_to(root.resolve()):
        raise ValueError(f"a run's file lies outside its study folder: {rel}")
    return path


def write_files(out: Path, files: Files, last: tuple[str, ...] = ()) -> None:
    """Write ``files`` into ``out``, each atomically, the names in ``last`` (what marks a run
    done) after the others, so an interrupted write never leaves a run that looks done."""

    def order(rel: str) -> bool:
        return rel.rsplit("/", 1)[-1] in last

    for rel in sorted(files, key=order):
        path = _inside(out, rel)
        path.parent.mkdir(parents=True, exist_ok=True)
        part = path.with_name(path.name + ".part")
        part.write_bytes(files[rel])
        os.replace(part, path)


class Backend(Protocol):
    """Runs tasks: :meth:`submit` one, :meth:`wait` for at least one to end."""

    slots: int
    """How many tasks it runs at once."""

    def submit(self, run: Run, inputs: Files, home: str) -> Any: ...

    def wait(self, handles: list[Any]) -> list[tuple[Any, Files | BaseException]]: ...


class Runner(Protocol):
    """Something that opens a :class:`Backend` for the length of a study."""

    def open(self) -> Any: ...


def run_all(
    out: str | Path, runs: list[Run], runner: Runner, desc: str = "study", progress: bool = True
) -> None:
    """Every run of ``runs`` not yet in the study ``out``, each after the runs it needs, as
    many at once as ``runner`` has slots; their outputs written into ``out`` as they come.
    Raises :class:`RunsFailed` (after every other run is done) if some failed twice."""
    out = Path(out)
    names = {r.name for r in runs}
    if len(names) != len(runs):
        raise ValueError("two runs of a study share a folder")
    done = {r.name for r in runs if r.is_done(out)}
    # a run that others start from (a parent) is not needed once they are all done
    needed_by: dict[str, list[str]] = {}
    for r in runs:
        for n in r.needs:
            needed_by.setdefault(n, []).append(r.name)
    done |= {n for n, users in needed_by.items() if all(u in done for u in users)}
    missing = {n for r in runs for n in r.needs} - names
    if missing:
        raise ValueError(f"runs needed but not in the study: {sorted(missing)}")
    todo = [r for r in runs if r.name not in done]
    attempts: dict[str, int] = {}
    failed: dict[str, Failure] = {}
    bar = tqdm(total=len(runs), initial=len(done), desc=desc, unit="run", disable=not progress)

    def show() -> None:
        bar.set_postfix_str(f"done {len(done)}, running {len(flight)}, failed {len(failed)}")

    flight: dict[Any, Run] = {}
    if not todo:
        bar.close()
        return
    with runner.open() as backend:
        while todo or flight:
            for r in list(todo):
                if len(flight) >= backend.slots:
                    break
                lost = [n for n in r.needs if n in failed]
                if lost:
                    todo.remove(r)
                    failed[r.name] = Failure(r, f"the run it starts from failed: {lost[0]}", 0)
                    log.warning("%s", failed[r.name])
                elif all(n in done for n in r.needs):
                    todo.remove(r)
                    attempts[r.name] = attempts.get(r.name, 0) + 1
                    inputs = read_files(out, [*r.needs, r.name])
                    flight[backend.submit(r, inputs, str(out))] = r
            show()
            if not flight:
                break
            for handle, outcome in backend.wait(list(flight)):
                r = flight.pop(handle)
                if isinstance(outcome, BaseException):
                    error = describe(outcome)
                    if attempts[r.name] < ATTEMPTS:
                        log.warning("%s failed: %s; retrying it once", r.label(), error)
                        todo.insert(0, r)
                    else:
                        failed[r.name] = Failure(r, error, attempts[r.name])
                        log.warning("%s", failed[r.name])
                else:
                    write_files(out, outcome, last=r.done_files)
                    done.add(r.name)
                    bar.update()
            show()
    bar.close()
    if failed:
        raise RunsFailed(out, list(failed.values()))


def describe(exc: BaseException) -> str:
    """One line for a task's error: the exception raised inside the task (Ray wraps it)."""
    cause = getattr(exc, "cause", None)
    if isinstance(cause, BaseException):
        exc = cause
    text = str(exc).strip().splitlines()
    line = f"{type(exc).__name__}: {text[-1] if text else ''}".rstrip(": ")
    return line if len(line) <= ERROR_CHARS else line[: ERROR_CHARS - 3] + "..."


class _InProcess:
    slots = 1

    def __init__(self) -> None:
        self._done: dict[int, Files | BaseException] = {}
        self._next = 0

    def submit(self, run: Run, inputs: Files, home: str) -> int:
        self._next += 1
        try:
            self._done[self._next] = execute(run.call, run.args, inputs, run.name, home)
        except Exception as exc:  # reported and retried like a failed Ray task
            self._done[self._next] = exc
        return self._next

    def wait(self, handles: list[int]) -> list[tuple[int, Files | BaseException]]:
        return [(h, self._done.pop(h)) for h in handles]


class LocalRunner:
    """Every task in this process, one after another (tests, and the reference that a run on
    Ray must reproduce)."""

    def open(self) -> Any:
        from contextlib import nullcontext

        return nullcontext(_InProcess())


class _OnRay:
    def __init__(self, ray: Any, slots: int):
        self.ray = ray
        self.slots = slots
        self.task = one_cpu_task(ray, execute)

    def submit(self, run: Run, inputs: Files, home: str) -> Any:
        task = self.task.options(name=run.name)
        return task.remote(run.call, run.args, inputs, run.name, home)

    def wait(self, handles: list[Any]) -> list[tuple[Any, Files | BaseException]]:
        ready, _ = self.ray.wait(handles, num_returns=1)
        outcomes: list[tuple[Any, Files | BaseException]] = []
        for handle in ready:
            try:
                outcomes.append((handle, self.ray.get(handle)))
            except Exception as exc:  # the task's error, a lost worker or node
                outcomes.append((handle, exc))
        return outcomes


@dataclass
class RayRunner:
    """Every task on Ray, one CPU each: on the cluster at ``address`` (else ``RAY_ADDRESS``),
    or, with neither, on a local Ray started on this machine with ``cpus`` CPUs and stopped
    when the study ends. A Ray this process already joined (``ray.init``) is used as it is."""

    address: str | None = None
    cpus: int = 1

    def target(self) -> str | None:
        """The cluster it joins, or None for a local Ray of its own."""
        return self.address or os.environ.get("RAY_ADDRESS") or None

    def open(self) -> Any:
        from contextlib import contextmanager

        @contextmanager
        def session() -> Iterator[_OnRay]:
            with ray_session(self.target(), local_cpus=self.cpus) as ray:
                yield _OnRay(ray, cluster_cpus(ray))

        return session()
