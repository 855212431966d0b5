"""Execute benchmark cases: each in its own subprocess, with a time limit.

Three ways, same results:

* sequential (``jobs=1``): one worker process at a time;
* ``jobs=N``: up to N worker processes at once on this machine;
* ``scheduler=ADDRESS``: each case is a task on an existing Dask distributed
  cluster; the task itself starts the worker subprocess on the Dask worker's
  machine (so a hang or crash still costs only that case).

:func:`run_case` is the unit of work in all three: it never raises for a bad
case; it returns a result dict whose ``status`` is a solver status, or
``"error"`` (the solve raised), ``"timeout"`` (killed at the limit) or
``"crashed"`` (the process died without a result).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from concurrent.futures import FIRST_COMPLETED, ThreadPoolExecutor, wait
from contextlib import contextmanager
from typing import Any, Callable, Sequence

#: Statuses the runner adds to the solver statuses.
RUNNER_STATUSES = ("error", "timeout", "crashed")


def _env(case: dict) -> dict:
    env = dict(os.environ)
    paths = [p for p in (case.get("sys_path") or []) + sys.path if p and os.path.isdir(p)]
    env["PYTHONPATH"] = os.pathsep.join(dict.fromkeys(paths))
    env.setdefault("OMP_NUM_THREADS", "1")      # one BLAS thread per case: cases run side by side
    env.setdefault("OPENBLAS_NUM_THREADS", "1")
    env["PYTHONUNBUFFERED"] = "1"
    env["OCPKIT_BENCH_PARENT"] = str(os.getpid())     # the worker ends when this process dies (worker.py)
    return env


def _tail(path: str, n: int = 2000) -> str:
    try:
        with open(path, "rb") as fh:
            fh.seek(0, os.SEEK_END)
            size = fh.tell()
            fh.seek(max(0, size - n))
            return fh.read().decode("utf-8", "replace")
    except OSError:
        return ""


#: the worker processes running now (killed, with their process groups, when the run is interrupted)
RUNNING: set = set()
RUNNING_LOCK = threading.Lock()
#: set by :func:`kill_running`: a worker started after it (in another thread) is killed at once
STOPPING = threading.Event()


def kill_running() -> None:
    """Kill every worker process this process started and that still runs (Ctrl-C, SIGTERM)."""
    with RUNNING_LOCK:
        STOPPING.set()
        procs = list(RUNNING)
    for proc in procs:
        kill_group(proc)


@contextmanager
def signals_deferred():
    """In the main thread, SIGINT and SIGTERM that arrive inside the block are delivered when it
    ends (so a worker is never started without being registered to be killed)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    held: list[int] = []
    old = {sig: signal.signal(sig, lambda signum, frame: held.append(signum))
           for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for sig, handler in old.items():
            signal.signal(sig, handler)
        for sig in held:
            signal.raise_signal(sig)


def kill_group(proc: subprocess.Popen) -> None:
    try:
        os.killpg(proc.pid, signal.SIGKILL)   # the worker's own group (it is its leader)
    except (ProcessLookupError, PermissionError):
        pass


def run_case(case: dict, timeout: float = 120.0, python: str | None = None,
             keep_log: bool = False, tmp_root: str | None = None) -> dict:
    """Run one case in a fresh ``python -m ocp.bench.worker`` process.

    Parameters
    ----------
    case : dict
        A case from :func:`ocp.bench.cases.build_cases`.
    timeout : float
        Seconds before the worker (and its process group) is killed.
    python : str, optional
        Interpreter (default: this one).
    keep_log : bool
        Keep the worker's full output in ``result["log"]`` (default: only the
        tail, and only when the case failed).
    tmp_root : str, optional
        Where the case's temporary folder goes (default: the system's); removed when the case
        ends, also when the run is interrupted (the worker is killed first).

    Returns
    -------
    dict
        The case fields plus the result fields (see :data:`ocp.bench.worker.RESULT_FIELDS`)
        and ``process_time_s`` (the subprocess's wall time, imports included).
    """
    python = python or sys.executable
    with tempfile.TemporaryDirectory(prefix="ocpbench-", dir=tmp_root) as tmp:
        cpath = os.path.join(tmp, "case.json")
        rpath = os.path.join(tmp, "result.json")
        lpath = os.path.join(tmp, "worker.log")
        with open(cpath, "w") as fh:
            json.dump(case, fh, default=str)
        t0 = time.perf_counter()
        with open(lpath, "wb") as log:
            timed_out, rc = run_worker([python, "-m", "ocp.bench.worker", cpath, rpath], log, _env(case), timeout)
        elapsed = time.perf_counter() - t0
        result = worker_result(rpath, timed_out, rc, timeout)
        if keep_log or result.get("status") in RUNNER_STATUSES:
            result["log_tail"] = _tail(lpath)
    out = {k: v for k, v in case.items() if k not in ("sys_path",)}
    out.update(result)
    out["process_time_s"] = elapsed
    return out


def run_worker(command: list[str], log, env: dict, timeout: float) -> tuple[bool, int | None]:
    """Run a worker in its own process group until it ends or ``timeout`` (then its group is
    killed): (timed out, return code).  Any exception here (Ctrl-C, SIGTERM) kills it first."""
    proc, timed_out = None, False
    try:
        with signals_deferred():
            proc = subprocess.Popen(command, stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT,
                                    env=env, start_new_session=True)
            with RUNNING_LOCK:
                RUNNING.add(proc)
                stopping = STOPPING.is_set()
        if stopping:
            kill_group(proc)
        proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        timed_out = True
        kill_group(proc)
        proc.wait()
    except BaseException:
        if proc is not None:
            kill_group(proc)
            proc.wait()
        raise
    finally:
        with RUNNING_LOCK:
            RUNNING.discard(proc)
    return timed_out, proc.returncode


def worker_result(rpath: str, timed_out: bool, rc: int | None, timeout: float) -> dict[str, Any]:
    """What a worker left: its result, or the runner's status (``timeout``, ``crashed``)."""
    if timed_out:
        return {"status": "timeout", "success": False, "message": f"killed after the per-case limit of {timeout:g} s"}
    if os.path.exists(rpath):
        try:
            with open(rpath) as fh:
                return json.load(fh)
        except (OSError, ValueError) as exc:
            return {"status": "crashed", "success": False, "returncode": rc,
                    "message": f"worker result unreadable ({exc})"}
    how = f"signal {signal.Signals(-rc).name}" if rc is not None and rc < 0 else f"exit status {rc}"
    return {"status": "crashed", "success": False, "returncode": rc,
            "message": f"worker process died ({how}) without writing a result"}


class _Progress:
    """A rich progress bar with the running case(s) and their elapsed time."""

    def __init__(self, total: int, enabled: bool):
        self.enabled = enabled and total > 0
        self.running: dict[str, float] = {}
        self.progress = None
        if not self.enabled:
            return
        from rich.console import Console
        from rich.progress import (BarColumn, MofNCompleteColumn, Progress, ProgressColumn,
                                   TextColumn, TimeElapsedColumn)
        from rich.text import Text

        outer = self

        class Current(ProgressColumn):
            def render(self, task):  # noqa: D401 - rich hook
                now = time.perf_counter()
                if not outer.running:
                    return Text("")
                parts = [f"{now - t:4.1f}s {cid}" for cid, t in list(outer.running.items())[:3]]
                more = len(outer.running) - 3
                return Text(" | ".join(parts) + (f" (+{more})" if more > 0 else ""), style="cyan")

        self.progress = Progress(TextColumn("[bold]ocp bench"), BarColumn(bar_width=16),
                                 MofNCompleteColumn(), TimeElapsedColumn(), Current(),
                                 TextColumn("{task.fields[tally]}"),
                                 console=Console(stderr=True), refresh_per_second=4)
        self.progress.start()
        self.task = self.progress.add_task("cases", total=total, tally="")
        self.tally: dict[str, int] = {}

    def start(self, cid: str) -> None:
        self.running[cid] = time.perf_counter()

    def done(self, cid: str, status: str) -> None:
        self.running.pop(cid, None)
        if self.progress is not None:
            self.tally[status] = self.tally.get(status, 0) + 1
            tally = " ".join(f"{k}:{v}" for k, v in sorted(self.tally.items()))
            self.progress.update(self.task, advance=1, tally=tally)

    def close(self) -> None:
        if self.progress is not None:
            self.progress.stop()


def run_cases(cases: Sequence[dict], timeout: float = 120.0, jobs: int = 1,
              scheduler: str | Any | None = None, progress: bool = True,
              on_result: Callable[[dict], None] | None = None, tmp_root: str | None = None) -> list[dict]:
    """Run cases and return their results in the order of ``cases``.

    Parameters
    ----------
    cases : sequence of dict
    timeout : float
        Per-case time limit in seconds.
    jobs : int
        Parallel local worker processes (ignored with ``scheduler``).
    scheduler : str or distributed.Client, optional
        Address of a Dask distributed scheduler (``tcp://host:8786``) or a Client.
    progress : bool
        Show the live progress bar (stderr).
    on_result : callable, optional
        Called with each result as it arrives (the bench's journal).
    tmp_root : str, optional
        Where the local cases' temporary folders go (see :func:`run_case`).

    An interruption (Ctrl-C, SIGTERM) kills the running workers and propagates; the results
    handed to ``on_result`` before it are kept by the caller.
    """
    cases = list(cases)
    results: list[dict | None] = [None] * len(cases)
    bar = _Progress(len(cases), progress)
    STOPPING.clear()

    def finish(i: int, r: dict) -> None:
        results[i] = r
        bar.done(cases[i]["id"], r.get("status", "?"))
        if on_result is not None:
            on_result(r)

    try:
        if scheduler is not None:
            _run_dask(cases, timeout, scheduler, bar, finish)
        elif jobs <= 1:
            for i, c in enumerate(cases):
                bar.start(c["id"])
                finish(i, run_case(c, timeout, tmp_root=tmp_root))
        else:
            _run_pool(cases, timeout, int(jobs), bar, finish, tmp_root)
    except BaseException:
        kill_running()
        raise
    finally:
        bar.close()
    return [r for r in results if r is not None]


def _run_pool(cases: list[dict], timeout: float, jobs: int, bar: _Progress, finish: Callable[[int, dict], None],
              tmp_root: str | None) -> None:
    """Up to ``jobs`` cases at once in threads (each waits for its worker process)."""
    with ThreadPoolExecutor(max_workers=jobs) as pool:
        pending = {}
        it = iter(enumerate(cases))

        def submit_next() -> bool:
            try:
                i, c = next(it)
            except StopIteration:
                return False
            bar.start(c["id"])
            pending[pool.submit(run_case, c, timeout, tmp_root=tmp_root)] = i
            return True

        try:
            for _ in range(jobs):
                submit_next()
            while pending:
                done, _ = wait(list(pending), return_when=FIRST_COMPLETED)
                for f in done:
                    finish(pending.pop(f), f.result())
                    submit_next()
        except BaseException:
            kill_running()              # the threads' workers end, so the pool can shut down
            for f in pending:
                f.cancel()
            raise


#: seconds a scheduler address may take to answer before ``--scheduler`` fails
SCHEDULER_TIMEOUT_S = 5.0
SCHEDULER_PROTOCOLS = ("tcp", "tls", "inproc", "ucx", "ws", "wss")


def scheduler_address(address: str) -> tuple[str, str, int | None]:
    """``(protocol, host, port)`` of a Dask scheduler address (``tcp://host:8786`` or ``host:8786``);
    a malformed one raises :class:`ocp.MethodOptionError`."""
    from urllib.parse import urlsplit

    from ..errors import MethodOptionError

    text = str(address).strip()
    parts = urlsplit(text if "://" in text else f"tcp://{text}")
    try:
        port = parts.port
    except ValueError:
        port = -1
    if parts.scheme not in SCHEDULER_PROTOCOLS or (parts.scheme != "inproc" and (not parts.hostname or
                                                                                port is None or port < 0)):
        raise MethodOptionError(
            f"--scheduler {text!r} is not the address of a Dask scheduler: give PROTOCOL://HOST:PORT "
            f"(e.g. tcp://127.0.0.1:8786; protocols: {', '.join(SCHEDULER_PROTOCOLS)})")
    return parts.scheme, parts.hostname or "", port


def connect_scheduler(address: str, timeout: float = SCHEDULER_TIMEOUT_S):
    """A ``distributed.Client`` of the scheduler at ``address``, or at once an error: a malformed
    address (:class:`ocp.MethodOptionError`), nothing listening there or no answer within
    ``timeout`` seconds (:class:`ocp.SolverError`)."""
    import socket

    from ..errors import SolverError

    protocol, host, port = scheduler_address(address)
    try:
        from distributed import Client
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise SolverError("--scheduler needs dask.distributed: pip install 'ocpkit[dask]' "
                          f"(import failed: {exc})") from exc
    if protocol in ("tcp", "tls", "ws", "wss"):
        try:
            socket.create_connection((host, port), timeout=timeout).close()
        except OSError as exc:
            raise SolverError(f"--scheduler {address!r}: no Dask scheduler reachable at {host}:{port} "
                              f"({exc.strerror or exc}); start one (dask scheduler) or fix the address") from None
    try:
        return Client(address, timeout=timeout)
    except Exception as exc:  # noqa: BLE001 - whatever answers there, it is not a usable scheduler
        raise SolverError(f"--scheduler {address!r}: no Dask scheduler answered there within {timeout:g} s "
                          f"({type(exc).__name__}: {str(exc)[:200]})") from None


def _run_dask(cases: list[dict], timeout: float, scheduler: Any, bar: _Progress,
              finish: Callable[[int, dict], None]) -> None:
    own = not hasattr(scheduler, "submit")
    client = connect_scheduler(scheduler) if own else scheduler
    from distributed import as_completed

    try:
        futures = {}
        for i, c in enumerate(cases):
            f = client.submit(run_case, c, timeout, key=f"ocpbench-{i}-{c['id']}", pure=False)
            futures[f] = i
            bar.start(c["id"])
        for f in as_completed(list(futures)):
            i = futures[f]
            try:
                r = f.result()
            except Exception as exc:  # noqa: BLE001 - a lost Dask worker costs one case
                r = {k: v for k, v in cases[i].items() if k != "sys_path"}
                r.update({"status": "crashed", "success": False,
                          "message": f"dask task failed: {type(exc).__name__}: {exc}"})
            finish(i, r)
    finally:
        if own:
            client.close()
