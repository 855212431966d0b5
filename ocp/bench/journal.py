"""The output folder of a bench run: its lock, its journal and what a new run may do with it.

``--out DIR`` holds, while a run goes on,

* ``.lock``: held (``fcntl.flock``) by the run; a second run into the same folder is refused at
  once (the kernel releases the lock when the holder dies, even by ``kill -9``, so there is no
  stale lock);
* ``journal.jsonl``: one line per finished case, appended (and fsynced) as each case ends, after
  a first line that names the journal; a run that is interrupted, terminated or killed keeps every
  finished case there, and ``--resume`` runs only the cases it lacks (a line cut short by a kill is
  dropped);
* ``.tmp/``: the cases' temporary folders (removed as each case ends; a killed run's are removed
  by the next run into the folder);

and, at the end, ``results.csv``, ``report.md`` and the figures, then ``results.json`` last (each
atomically): a folder with ``results.json`` holds a *finished* run.  A new run into a finished
folder needs ``--force`` (which removes the old outputs first, so a folder never mixes two runs)
or ``--resume``; into an unfinished one (a journal, no ``results.json``) ``--resume`` or
``--force``.
"""

from __future__ import annotations

import json
import os
import shutil
import socket
import time
from pathlib import Path
from typing import Any, Sequence

from ..errors import OutputPathError

JOURNAL = "journal.jsonl"
JOURNAL_SCHEMA = "ocpkit-bench-journal/1"
LOCK = ".lock"
TMP = ".tmp"
#: the outputs of a finished run; ``results.json`` is written last and marks the run finished
OUTPUTS = ("results.csv", "report.md", "error_vs_nodes.png", "wall_time_vs_nodes.png",
           "performance_profiles.png", "results.json")


class BenchFolder:
    """``--out DIR`` of one run: :meth:`open` takes the lock and decides what happens to what is
    there; :meth:`record` appends a finished case to the journal; :meth:`close` releases the lock."""

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        self.lock_fd: int | None = None
        self.done: dict[str, dict] = {}        # case key -> result, from the journal (resume)

    @property
    def journal(self) -> Path:
        return self.path / JOURNAL

    @property
    def tmp(self) -> Path:
        return self.path / TMP

    def open(self, resume: bool = False, force: bool = False) -> "BenchFolder":
        from ..files import check_folder_target

        check_folder_target(self.path, "--out")
        self.lock()
        try:
            self.prepare(resume, force)
        except BaseException:
            self.close()
            raise
        return self

    def lock(self) -> None:
        """Hold ``.lock``; another run holding it is an error naming it."""
        import fcntl

        fd = os.open(self.path / LOCK, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            holder = os.pread(fd, 200, 0).decode("utf-8", "replace").strip() or "another process"
            os.close(fd)
            raise OutputPathError(
                f"--out {str(self.path)!r} is in use by another `ocp bench` ({holder}); wait for it to "
                "finish or choose another --out") from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"pid {os.getpid()} on {socket.gethostname()} since "
                      f"{time.strftime('%Y-%m-%d %H:%M:%S')}\n".encode(), 0)
        self.lock_fd = fd

    def prepare(self, resume: bool, force: bool) -> None:
        """Refuse, resume or clear what the folder holds; remove a killed run's temporary folders."""
        finished = (self.path / "results.json").exists()
        started = self.journal.exists()
        if force:
            for name in OUTPUTS + (JOURNAL,):
                (self.path / name).unlink(missing_ok=True)
        elif resume:
            self.done = read_journal(self.journal) if started else {}
        elif finished:
            raise OutputPathError(
                f"--out {str(self.path)!r} holds a finished run (results.json); --force replaces it, "
                "--resume adds the cases it lacks, or choose another --out")
        elif started:
            n = len(read_journal(self.journal))
            raise OutputPathError(
                f"--out {str(self.path)!r} holds an unfinished run ({JOURNAL}: {n} finished case(s)); "
                "--resume continues it, --force starts over")
        shutil.rmtree(self.tmp, ignore_errors=True)
        self.tmp.mkdir(exist_ok=True)
        if not self.journal.exists():
            self.append({"journal": JOURNAL_SCHEMA, "started": time.strftime("%Y-%m-%dT%H:%M:%S%z")})

    def append(self, record: dict) -> None:
        """One line at the end of the journal, on disk before this returns."""
        line = json.dumps(record, default=str, allow_nan=True) + "\n"
        fd = os.open(self.journal, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
        try:
            os.write(fd, line.encode("utf-8"))
            os.fsync(fd)
        finally:
            os.close(fd)

    def record(self, result: dict) -> None:
        """A finished case into the journal."""
        from .cases import case_key

        self.append({"case_key": case_key(result), "result": result})

    def close(self) -> None:
        """Release the lock; remove the temporary folders."""
        shutil.rmtree(self.tmp, ignore_errors=True)
        if self.lock_fd is not None:
            os.close(self.lock_fd)
            self.lock_fd = None


def read_journal(path: Path) -> dict[str, dict]:
    """Case key -> result of every complete line of a journal.  A last line cut short (the run was
    killed while writing it) is dropped and cut off the file, so that the next line starts on
    its own; a damaged line elsewhere is an error."""
    data = path.read_bytes()
    end = data.rfind(b"\n") + 1
    if end < len(data):
        with open(path, "rb+") as fh:
            fh.truncate(end)
    out: dict[str, dict] = {}
    for number, raw in enumerate(data[:end].splitlines(), 1):
        try:
            entry = json.loads(raw)
        except (ValueError, RecursionError):
            raise OutputPathError(f"{str(path)!r} line {number} is not JSON: the journal is damaged; "
                                  "--force starts the run over") from None
        if isinstance(entry, dict) and "case_key" in entry and isinstance(entry.get("result"), dict):
            out[entry["case_key"]] = entry["result"]
    return out


def pending(cases: Sequence[dict], done: dict[str, dict]) -> list[dict]:
    """The cases the journal has no result for."""
    from .cases import case_key

    return [c for c in cases if case_key(c) not in done]


def in_case_order(cases: Sequence[dict], done: dict[str, dict], new: Sequence[dict]) -> list[dict[str, Any]]:
    """The results of ``cases`` in their order: from the journal or from this run."""
    from .cases import case_key

    by_key = dict(done)
    by_key.update({case_key(r): r for r in new})
    return [by_key[case_key(c)] for c in cases if case_key(c) in by_key]
