"""Files ocpkit writes: lossless JSON values, atomic writes, and checked targets.

Floats are written with Python's shortest round-trip representation, so every array and number
reads back bit-identical; NaN and infinities are written as the JSON extensions
``NaN``/``Infinity``; numpy arrays carry their dtype and shape.  A file is written to a temporary
file in the same folder, flushed to disk and renamed into place (:func:`write_text_atomic`,
:func:`atomic_path` for writers that want a path, e.g. ``savefig``), so a crash or a full disk
never leaves a half-written file where a good one was.  A target that is not a regular file
(``/dev/stdout``, a pipe) is written directly.  :func:`check_file_target` and
:func:`check_folder_target` test a target before anything runs; :func:`output_error` is the
one-line error of a write that failed.
"""

from __future__ import annotations

import json
import os
import stat
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Iterator

import numpy as np

from .errors import OutputPathError, SolutionFileError


def encode(obj: Any) -> Any:
    """``obj`` as JSON-ready values (numpy arrays as ``{"__array__", "dtype", "shape"}``)."""
    if isinstance(obj, np.ndarray):
        return {"__array__": obj.tolist(), "dtype": str(obj.dtype), "shape": list(obj.shape)}
    if isinstance(obj, (np.floating,)):
        return float(obj)
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (np.bool_,)):
        return bool(obj)
    if isinstance(obj, dict):
        return {str(k): encode(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [encode(v) for v in obj]
    return obj


def decode(obj: Any) -> Any:
    """The inverse of :func:`encode`."""
    if isinstance(obj, dict):
        if "__array__" in obj:
            a = np.asarray(obj["__array__"], dtype=obj.get("dtype", "float64"))
            return a.reshape(obj["shape"])
        return {k: decode(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [decode(v) for v in obj]
    return obj


def _process_umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


#: read once, when ocpkit is imported (reading it means setting it for an instant)
UMASK = _process_umask()


def file_mode(path: Path) -> int:
    """The permissions a written file gets: those of the file it replaces, else what a plain
    ``open(path, "w")`` would give (0o666 less the umask), not ``mkstemp``'s 0o600."""
    try:
        return stat.S_IMODE(os.stat(path).st_mode)
    except OSError:
        return 0o666 & ~UMASK


def is_special(path: Path) -> bool:
    """Whether ``path`` exists and is not a regular file (a device such as ``/dev/stdout``, a pipe):
    it is written directly, it cannot be replaced by a rename."""
    try:
        mode = os.stat(path).st_mode
    except OSError:
        return False
    return not stat.S_ISREG(mode) and not stat.S_ISDIR(mode)


@contextmanager
def atomic_path(path) -> Iterator[Path]:
    """A temporary path beside ``path`` (same suffix, so writers infer the format) that is fsynced
    and renamed onto ``path`` when the block ends without an exception, and removed otherwise;
    the folder is created when missing."""
    path = Path(path)
    if is_special(path):
        yield path
        return
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=f".tmp{path.suffix}", dir=str(path.parent))
    os.close(fd)
    try:
        os.chmod(tmp, file_mode(path))
        yield Path(tmp)
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def write_text_atomic(path, text: str) -> None:
    """Write ``text`` to ``path`` atomically (a temporary file in the same folder, fsync, rename);
    the folder is created when missing.  A target that is not a regular file (:func:`is_special`)
    is written directly."""
    path = Path(path)
    if is_special(path):
        with open(path, "w", encoding="utf-8") as fh:
            fh.write(text)
            fh.flush()
        return
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=str(path.parent))
    try:
        os.fchmod(fd, file_mode(path))
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


#: The key of a file's checksum (:func:`content_checksum`).
CHECKSUM_KEY = "checksum"


def content_checksum(record: dict) -> str:
    """``"sha256:<hex>"`` of a JSON record's content: every key but :data:`CHECKSUM_KEY`, written
    canonically (sorted keys, no spaces, floats as Python writes them), so the same content gives
    the same checksum however it was formatted, and a changed digit gives another one."""
    import hashlib

    body = {k: v for k, v in record.items() if k != CHECKSUM_KEY}
    text = json.dumps(body, sort_keys=True, separators=(",", ":"), allow_nan=True)
    return "sha256:" + hashlib.sha256(text.encode("utf-8")).hexdigest()


def with_checksum(record: dict) -> dict:
    """``record`` with its :func:`content_checksum` under :data:`CHECKSUM_KEY`."""
    return {**record, CHECKSUM_KEY: content_checksum(record)}


def write_json_atomic(path, data: Any, **dump_options: Any) -> None:
    """``data`` as JSON (``json.dumps(data, **dump_options)`` and a newline) to ``path``, atomically."""
    write_text_atomic(path, json.dumps(data, **dump_options) + "\n")


def output_error(what: str, path, exc: OSError) -> OutputPathError:
    """The one-line error of a write of ``what`` (e.g. ``"--json"``) to ``path`` that failed."""
    reason = exc.strerror or str(exc)
    kept = "" if is_special(Path(path)) else "; a file that was there is unchanged"
    return OutputPathError(f"cannot write {what} {str(path)!r}: {reason}{kept}")


def check_file_target(path, what: str) -> None:
    """Raise :class:`ocp.errors.OutputPathError` unless a file can be written at ``path``: not a
    folder, its folder creatable and writable (a temporary file is made and removed there, which
    also finds read-only mounts).  Devices such as ``/dev/stdout`` pass (written directly)."""
    p = Path(path)
    if p.is_dir():
        raise OutputPathError(f"{what} {str(path)!r} is a folder; give a file path (e.g. {str(p / 'out.json')!r})")
    if is_special(p):
        return
    probe_folder(p.parent, what, path)


def check_folder_target(path, what: str) -> None:
    """Raise :class:`ocp.errors.OutputPathError` unless ``path`` is (or can be made) a writable folder."""
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise OutputPathError(f"{what} {str(path)!r} is a file, not a folder; give a folder path "
                              "(it is created when missing)")
    probe_folder(p, what, path)


def probe_folder(folder: Path, what: str, target) -> None:
    """Create ``folder`` when missing and make and remove a temporary file in it."""
    for above in [folder, *folder.parents]:
        if above.exists():
            if not above.is_dir():
                raise OutputPathError(f"cannot write {what} {str(target)!r}: {str(above)!r} is a file, not a "
                                      "folder; choose a writable place")
            break
    try:
        folder.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=".ocpkit-probe-", dir=str(folder))
        os.close(fd)
        os.unlink(tmp)
    except OSError as exc:
        reason = exc.strerror or str(exc)
        raise OutputPathError(f"cannot write {what} {str(target)!r}: {reason} (folder {str(folder)!r}); "
                              "choose a writable place") from None


def read_json(path, what: str) -> Any:
    """The JSON value of the file at ``path`` (``what`` names it in errors): a missing, unreadable,
    truncated, corrupt or too deeply nested file raises :class:`ocp.SolutionFileError`."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise SolutionFileError(f"no {what} at {str(path)!r}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise SolutionFileError(f"cannot read {what} {str(path)!r}: {exc}") from exc
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise SolutionFileError(
            f"{str(path)!r} is truncated or corrupt (invalid JSON at line {exc.lineno}, "
            f"column {exc.colno}); re-run to regenerate it") from exc
    except RecursionError:
        raise SolutionFileError(f"{str(path)!r} is nested too deeply to be a {what} (refused)") from None
