"""Where trial tasks run: a local process pool or Ray tasks, behind one small interface.

A backend accepts tasks ``fn(*args)`` up to its ``capacity`` and hands back finished ones; the
runner does the bookkeeping (what is left, retries, writing results). A task that dies with its
worker (a segfault, the OOM killer, a Ray node lost) comes back as a :class:`TaskCrashed` outcome
instead of taking the whole run down.
"""

from __future__ import annotations

import multiprocessing
import os
import select
import threading
import time
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any, Protocol

from geql.errors import ConfigError

# Imported once by the fork server, so every worker it forks starts with these already loaded.
_PRELOAD = ["geql.experiments.trials", "numpy", "gymnasium", "geql"]


class TaskCrashed(Exception):
    """A task whose worker died; the runner retries its trials one by one."""


class Backend(Protocol):
    """What the runner needs from an execution backend."""

    capacity: int

    def submit(self, key: Any, fn: Callable[..., Any], *args: Any) -> None: ...

    def wait_some(self) -> list[tuple[Any, Any]]:
        """Block until at least one task is done; ``(key, result or TaskCrashed)`` pairs."""
        ...

    def close(self) -> None: ...


def _exit_with(pid: int) -> None:
    """Worker initializer: exit as soon as process ``pid`` (the run's own process) is gone.

    Killing ``geql run`` (SIGTERM, SIGKILL) must not leave workers computing behind it. The fork
    server does not help: every worker holds its liveness pipe open, so a watcher thread waits
    on a pidfd of the run's process (Linux), or polls it elsewhere.
    """

    def watch() -> None:
        try:
            handle = os.pidfd_open(pid)
        except (AttributeError, OSError):
            handle = None
        if handle is not None:
            select.select([handle], [], [])  # readable once the process has exited
        else:
            while True:
                time.sleep(0.5)
                try:
                    os.kill(pid, 0)
                except ProcessLookupError:
                    break
                except PermissionError:
                    continue
        os._exit(1)

    if os.getpid() != pid:
        threading.Thread(target=watch, name="geql-parent-watch", daemon=True).start()


def check_reachable(address: str, timeout: float = 3.0) -> None:
    """A ConfigError at once if ``host:port`` accepts no connection (Ray would retry for long)."""
    import socket

    if address == "auto" or "://" in address or ":" not in address:
        return
    host, _, port = address.rpartition(":")
    try:
        with socket.create_connection((host, int(port)), timeout=timeout):
            pass
    except (OSError, ValueError) as error:
        raise ConfigError(f"no Ray cluster answers at {address} ({error})") from error


def default_workers() -> int:
    """All cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:
        return os.cpu_count() or 1


class LocalBackend:
    """A pool of worker processes reused for the whole run.

    Workers come from a fork server that has already imported geql, so a worker costs a fork,
    not an interpreter start and a NumPy/Numba import; the parent's threads (tqdm, Ray) are never
    forked.
    """

    def __init__(self, workers: int | None = None) -> None:
        workers = default_workers() if workers is None else workers
        if workers < 1:
            raise ConfigError(f"--workers must be >= 1, got {workers}")
        self.capacity = workers
        self._futures: dict[Future, tuple[Any, ProcessPoolExecutor]] = {}
        self._pool = self._new_pool()

    def _new_pool(self) -> ProcessPoolExecutor:
        methods = multiprocessing.get_all_start_methods()
        if "forkserver" in methods:
            context = multiprocessing.get_context("forkserver")
            context.set_forkserver_preload(_PRELOAD)
        else:
            context = multiprocessing.get_context("spawn")
        return ProcessPoolExecutor(
            max_workers=self.capacity,
            mp_context=context,
            initializer=_exit_with,
            initargs=(os.getpid(),),
        )

    def submit(self, key: Any, fn: Callable[..., Any], *args: Any) -> None:
        try:
            future = self._pool.submit(fn, *args)
        except BrokenProcessPool:
            self._restart()
            future = self._pool.submit(fn, *args)
        self._futures[future] = (key, self._pool)

    def wait_some(self) -> list[tuple[Any, Any]]:
        if not self._futures:
            return []
        done, _ = wait(list(self._futures), return_when=FIRST_COMPLETED)
        finished = []
        broken_pools = set()
        for future in done:
            key, pool = self._futures.pop(future)
            try:
                finished.append((key, future.result()))
            except BrokenProcessPool as error:
                broken_pools.add(pool)
                finished.append((key, TaskCrashed(f"worker process died: {error}")))
        # Every other task of a broken pool fails the same way; hand them back together.
        for future, (key, pool) in list(self._futures.items()):
            if pool in broken_pools:
                del self._futures[future]
                finished.append((key, TaskCrashed("worker pool broke while this task waited")))
        if self._pool in broken_pools:
            self._restart()
        return finished

    def _restart(self) -> None:
        self._pool.shutdown(wait=False, cancel_futures=True)
        self._pool = self._new_pool()

    def close(self) -> None:
        """Stop the pool; tasks still running are abandoned and their workers stopped.

        Tasks are left running only when the run stops early (Ctrl-C, SIGTERM, an error):
        waiting for them would keep a stopped run alive for as long as its longest trial.
        """
        abandoned = any(not future.done() for future in self._futures)
        for future in self._futures:
            future.cancel()
        self._futures.clear()
        if abandoned:
            _stop_workers(self._pool)
        self._pool.shutdown(wait=True, cancel_futures=True)


def _stop_workers(pool: ProcessPoolExecutor) -> None:
    """SIGTERM every worker of ``pool`` (Python 3.14 has ``terminate_workers`` for this)."""
    terminate = getattr(pool, "terminate_workers", None)
    if terminate is not None:
        terminate()
        return
    # Before 3.14 the executor keeps its processes in this private dict (pid -> Process).
    for process in list((getattr(pool, "_processes", None) or {}).values()):
        try:
            process.terminate()
        except (OSError, ValueError):  # already gone, or closed
            pass


class RayBackend:
    """Ray tasks, one CPU each, on an existing cluster (``address``) or a local Ray we start.

    Ray is an optional extra (``pip install geql[ray]``) and is imported only here.
    """

    def __init__(self, workers: int | None = None, address: str | None = None) -> None:
        try:
            import ray
        except ImportError as error:
            raise ConfigError(
                "the ray backend needs Ray: pip install 'geql[ray]' (or use --backend local)"
            ) from error
        if workers is not None and workers < 1:
            raise ConfigError(f"--workers must be >= 1, got {workers}")
        self._ray = ray
        self._started = False
        if not ray.is_initialized():
            if address:
                check_reachable(address)
                try:
                    ray.init(address=address, log_to_driver=False)
                except (ConnectionError, RuntimeError, ValueError) as error:
                    raise ConfigError(
                        f"cannot join the Ray cluster at {address}: {error}"
                    ) from error
            else:
                ray.init(
                    num_cpus=workers or default_workers(),
                    include_dashboard=False,
                    log_to_driver=False,
                )
            self._started = True
        cpus = int(ray.cluster_resources().get("CPU", 1))
        self.capacity = max(1, min(cpus, workers) if workers else cpus)
        self._remote: dict[Callable[..., Any], Any] = {}
        self._refs: dict[Any, Any] = {}

    def submit(self, key: Any, fn: Callable[..., Any], *args: Any) -> None:
        if fn not in self._remote:
            self._remote[fn] = self._ray.remote(num_cpus=1, max_retries=0)(fn)
        self._refs[self._remote[fn].remote(*args)] = key

    def wait_some(self) -> list[tuple[Any, Any]]:
        if not self._refs:
            return []
        ready, _ = self._ray.wait(list(self._refs), num_returns=1)
        finished = []
        for ref in ready:
            key = self._refs.pop(ref)
            try:
                finished.append((key, self._ray.get(ref)))
            except Exception as error:  # noqa: BLE001 - any Ray task failure is a crash here
                finished.append((key, TaskCrashed(f"ray task failed: {error}")))
        return finished

    def close(self) -> None:
        for ref in self._refs:
            self._ray.cancel(ref, force=True)
        self._refs.clear()
        if self._started:
            self._ray.shutdown()


def make_backend(
    name: str, workers: int | None = None, ray_address: str | None = None
) -> LocalBackend | RayBackend:
    """The backend called ``name`` (``local`` or ``ray``)."""
    if name == "local":
        if ray_address:
            raise ConfigError("--ray-address needs --backend ray")
        return LocalBackend(workers)
    if name == "ray":
        return RayBackend(workers, ray_address)
    raise ConfigError(f"unknown backend {name!r}; expected 'local' or 'ray'")
