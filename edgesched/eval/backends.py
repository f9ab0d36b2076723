"""Where the cells of ``edgesched eval`` run: ``--backend local`` (this process, or
``--jobs N`` worker processes) or ``--backend ray`` (one Ray task per cell, on a Ray
instance started in-process, or on a cluster with ``--address``).

Every backend runs the same pure function (:func:`execute`) on the same :class:`Task`s, so
the results are identical whatever ran them.  A task that raises is run again up to
``eval.max_retries`` times (Ray: ``max_retries`` + ``retry_exceptions=True``, so a worker
that dies is retried too); every attempt is counted, and a task still failing after the last
attempt is reported with its error, never dropped silently.

Test hook (documented, used by the tests and nothing else): the environment variable
``EDGESCHED_EVAL_FAIL_ONCE`` holds a comma-separated list of task keys (e.g.
``hover+static+lp+none/v50_u5/load30_seed1000``); each of those tasks raises
:class:`InjectedFailure` on its first attempt, whichever backend runs it.

Ray without ``--address`` starts a single-node instance in this process bound to loopback
only (``RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0`` makes Ray take 127.0.0.1 as the node address),
without dashboard, with ``ray.num_cpus`` CPUs (``--jobs`` overrides it) and a
``ray.object_store_mb`` object store, and shuts it down at the end.  With ``--address`` the
driver joins that cluster (``ray start --head`` on one machine, ``ray start --address=…`` on
the others) and leaves it running.  Traces go to the workers through the object store, so
the workers need no shared file system for their inputs.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import hashlib
import multiprocessing as mp
import os
import socket
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterator, Sequence

from edgesched.macro.llm.engine import LLM_THREADS_ENV

FAIL_ONCE_ENV = "EDGESCHED_EVAL_FAIL_ONCE"
BACKENDS = ("local", "ray")
THREAD_ENV = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


def worker_env(threads: int) -> dict[str, str]:
    """The thread limits a worker process starts with (``eval.worker_threads``): several
    workers with multi-threaded BLAS on few cores spin against each other.  A value the
    environment already sets is kept."""
    return {k: os.environ.get(k, str(int(threads))) for k in THREAD_ENV}


@contextlib.contextmanager
def child_env(env: dict[str, str]) -> Iterator[None]:
    """``env`` in os.environ while worker processes are started (they inherit it), then restored."""
    old = {k: os.environ.get(k) for k in env}
    os.environ.update(env)
    try:
        yield
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


class InjectedFailure(RuntimeError):
    """Raised by a task named in ``EDGESCHED_EVAL_FAIL_ONCE`` on its first attempt."""


def fail_once_keys(env: dict[str, str] | None = None) -> frozenset[str]:
    text = (os.environ if env is None else env).get(FAIL_ONCE_ENV, "")
    return frozenset(k.strip() for k in text.split(",") if k.strip())


@dataclass(frozen=True)
class Task:
    """One unit of work: ``kind`` "cell" (args: Cell, cfg, artifacts) or "view" (the
    allocation view's arguments); ``trace`` is the input trace it replays."""
    key: str
    kind: str
    trace: str
    args: tuple
    cost: int = 1                     # rough relative cost: the most expensive start first


@dataclass
class Outcome:
    """What the backend reports for a task: its result or its last error, and the attempts."""
    task: Task
    result: dict[str, Any] | None
    error: str = ""
    attempts: int = 1


@dataclass
class RunReport:
    done: list[Outcome] = field(default_factory=list)
    failed: list[Outcome] = field(default_factory=list)

    @property
    def retried(self) -> dict[str, int]:
        return {o.task.key: o.attempts for o in self.done + self.failed if o.attempts > 1}


def execute(task: Task, attempt: int, fail_once: frozenset[str], log_level: str | None,
            trace: str | None = None) -> dict[str, Any]:
    """Run one task (in whatever process); ``trace`` overrides the task's trace path."""
    from edgesched.eval import cells as runner

    runner.configure_logs(log_level)
    if attempt == 1 and task.key in fail_once:
        raise InjectedFailure(f"{FAIL_ONCE_ENV}: {task.key} fails on its first attempt")
    path = Path(trace or task.trace)
    t0 = time.perf_counter()
    if task.kind == "cell":
        cell, cfg, artifacts = task.args
        out = runner.run_cell(cell, path, cfg, artifacts)
    elif task.kind == "view":
        cfg, choice, method, slot, omega2, max_v, seed = task.args
        out = {"key": task.key, "view": runner.allocation_view(cfg, choice, method, path, slot, omega2, max_v, seed)}
    else:
        raise ValueError(f"unknown task kind {task.kind!r}")
    out["wall_s"] = time.perf_counter() - t0
    out["attempt"] = attempt
    return out


def _error_text(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {exc}".splitlines()[0][:500]


# ====================================================================== local
def run_local(tasks: Sequence[Task], jobs: int, max_retries: int, on_outcome: Callable[[Outcome], None],
              log_level: str | None, fail_once: frozenset[str],
              on_retry: Callable[[Task, int, str], None] | None = None, threads: int = 1) -> RunReport:
    """In this process (``jobs`` = 1) or in ``jobs`` spawned worker processes."""
    rep = RunReport()
    attempts = {t.key: 0 for t in tasks}

    def finish(o: Outcome) -> None:
        (rep.done if o.result is not None else rep.failed).append(o)
        on_outcome(o)

    if jobs <= 1:
        for t in tasks:
            while True:
                attempts[t.key] += 1
                try:
                    r = execute(t, attempts[t.key], fail_once, log_level)
                except Exception as exc:  # noqa: BLE001 - every failure is retried, then reported
                    if attempts[t.key] <= max_retries:
                        if on_retry:
                            on_retry(t, attempts[t.key], _error_text(exc))
                        continue
                    finish(Outcome(t, None, _error_text(exc), attempts[t.key]))
                else:
                    finish(Outcome(t, r, "", attempts[t.key]))
                break
        return rep
    from edgesched.eval.cells import configure_logs

    # each worker's llama.cpp gets its share of the cores: spinning threads on an oversubscribed
    # CPU slow every one of them down many times (replies do not depend on the thread count)
    llm = {LLM_THREADS_ENV: os.environ.get(LLM_THREADS_ENV, str(max(1, (os.cpu_count() or 2) // jobs)))}
    with child_env({**worker_env(threads), **llm}), cf.ProcessPoolExecutor(
            max_workers=jobs, mp_context=mp.get_context("spawn"), initializer=configure_logs,
            initargs=(log_level,)) as pool:
        def submit(t: Task) -> cf.Future:
            attempts[t.key] += 1
            return pool.submit(execute, t, attempts[t.key], fail_once, log_level)

        futs = {submit(t): t for t in tasks}
        while futs:
            done, _ = cf.wait(futs, return_when=cf.FIRST_COMPLETED)
            for f in done:
                t = futs.pop(f)
                try:
                    r = f.result()
                except Exception as exc:  # noqa: BLE001
                    if attempts[t.key] <= max_retries and not isinstance(exc, cf.process.BrokenProcessPool):
                        if on_retry:
                            on_retry(t, attempts[t.key], _error_text(exc))
                        futs[submit(t)] = t
                        continue
                    finish(Outcome(t, None, _error_text(exc), attempts[t.key]))
                else:
                    finish(Outcome(t, r, "", attempts[t.key]))
    return rep


# ====================================================================== ray
def import_ray(local: bool) -> Any:
    """``import ray``; for an in-process instance first make Ray take 127.0.0.1 as the node
    address (its services then listen on loopback only)."""
    if local:
        os.environ.setdefault("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "0")
    import ray

    if local and os.environ.get("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER") == "0":
        from ray._private import ray_constants  # imported before us: set what the env var sets
        ray_constants.ENABLE_RAY_CLUSTER = False
    return ray


def _attempt_counter_cls(ray: Any) -> Any:
    class AttemptCounter:
        """Counts the attempts of every task across workers (a task asks it when it starts)."""

        def __init__(self) -> None:
            self.n: dict[str, int] = {}

        def next(self, key: str) -> int:
            self.n[key] = self.n.get(key, 0) + 1
            return self.n[key]

        def get(self, key: str) -> int:
            return self.n.get(key, 0)

    return ray.remote(num_cpus=0)(AttemptCounter)


def materialize(task: Task, data: bytes) -> str:
    """The task's trace on this worker: its own path if that file holds these bytes (same
    machine or a shared file system), else a copy in the worker's temporary directory."""
    p = Path(task.trace)
    try:
        if p.is_file() and p.stat().st_size == len(data) and p.read_bytes() == data:
            return str(p)
    except OSError:
        pass
    d = Path(tempfile.gettempdir()) / "edgesched-ray-traces" / hashlib.sha256(data).hexdigest()[:16]
    out = d / p.name
    if not out.is_file():
        d.mkdir(parents=True, exist_ok=True)
        tmp = d / f".{p.name}.{os.getpid()}.tmp"
        tmp.write_bytes(data)
        tmp.replace(out)
    return str(out)


def ray_task(task: Task, trace_ref: list, fail_once: frozenset[str], counter: Any, log_level: str | None) -> dict:
    """The body of one Ray task (``trace_ref`` is a one-element list so Ray does not fetch
    the trace before the attempt is counted)."""
    import ray

    attempt = int(ray.get(counter.next.remote(task.key)))
    path = materialize(task, ray.get(trace_ref[0]))
    return execute(task, attempt, fail_once, log_level, trace=path)


def ray_init_kwargs(cfg: Any, address: str | None, jobs: int | None) -> dict[str, Any]:
    import logging

    kw: dict[str, Any] = {"log_to_driver": False, "logging_level": logging.WARNING, "include_dashboard": False,
                          "runtime_env": {"env_vars": {**worker_env(int(cfg.eval.worker_threads)),
                                                       LLM_THREADS_ENV: str(max(1, int(cfg.ray.cpus_per_cell)))}}}
    if address:
        kw["address"] = address
        return kw
    n = int(jobs) if jobs else int(cfg.ray.num_cpus) or (os.cpu_count() or 1)
    kw.update(num_cpus=n, object_store_memory=int(cfg.ray.object_store_mb) * 1024 * 1024)
    return kw


def probe_address(address: str, timeout_s: float = 5.0) -> None:
    """Fail fast when nothing listens at a ``HOST:PORT`` address (Ray itself retries for
    minutes); ``auto`` and ``ray://`` addresses are left to Ray."""
    from edgesched.eval.methods import EvalError

    if address == "auto" or "://" in address:
        return
    host, _, port = address.rpartition(":")
    try:
        socket.create_connection((host.strip("[]") or "127.0.0.1", int(port)), timeout=timeout_s).close()
    except (OSError, ValueError) as exc:
        raise EvalError(f"--address {address}: no Ray head answers there ({exc}); start one with "
                        f"`ray start --head --port PORT`, or leave --address out to start Ray in this process") from None


def run_ray(tasks: Sequence[Task], cfg: Any, address: str | None, jobs: int | None,
            on_outcome: Callable[[Outcome], None], log_level: str | None, fail_once: frozenset[str]) -> RunReport:
    """One Ray task per :class:`Task`, results handled in completion order (``ray.wait``)."""
    if address:
        probe_address(address)
    ray = import_ray(local=not address)
    started = False
    if not ray.is_initialized():
        try:
            ray.init(**ray_init_kwargs(cfg, address, jobs))
        except (ConnectionError, RuntimeError, ValueError) as exc:
            from edgesched.eval.methods import EvalError
            raise EvalError(f"--backend ray{' --address ' + address if address else ''}: {exc}") from exc
        started = True
    rep = RunReport()
    try:
        counter = _attempt_counter_cls(ray).remote()
        fn = ray.remote(ray_task).options(max_retries=int(cfg.eval.max_retries), retry_exceptions=True,
                                          num_cpus=float(cfg.ray.cpus_per_cell))
        refs: dict[str, Any] = {}
        pending: dict[Any, Task] = {}
        for t in tasks:
            if t.trace not in refs:
                refs[t.trace] = ray.put(Path(t.trace).read_bytes())
            pending[fn.remote(t, [refs[t.trace]], fail_once, counter, log_level)] = t
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            for ref in done:
                t = pending.pop(ref)
                try:
                    r = ray.get(ref)
                except Exception as exc:  # noqa: BLE001 - RayTaskError, WorkerCrashedError …
                    cause = getattr(exc, "cause", None) or exc
                    o = Outcome(t, None, _error_text(cause), int(ray.get(counter.get.remote(t.key))))
                    rep.failed.append(o)
                else:
                    o = Outcome(t, r, "", int(r.get("attempt", 1)))
                    rep.done.append(o)
                on_outcome(o)
    finally:
        if started:
            ray.shutdown()
    return rep
