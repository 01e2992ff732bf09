"""Atomic writes: every file cuco-bench writes appears whole or not at all (a temporary file beside it,
then a rename), and a write that cannot happen is a one-line error naming the path."""

from __future__ import annotations

import errno
import json
import os
import shutil
import stat
import tempfile
from pathlib import Path

import numpy as np

from .errors import UserError


class WriteError(OSError, UserError):
    """A file of the store could not be written (a full disk, no permission, ...): one line naming it.
    An ``OSError`` for code that handles those, and a ``ValueError`` so the CLI prints it as one line."""

    def __str__(self):
        return str(self.args[-1]) if self.args else ""


def write_error(path, exc: OSError) -> WriteError:
    """The :class:`WriteError` for ``exc`` raised while writing ``path``."""
    if exc.errno == errno.ENOSPC:
        return WriteError(exc.errno, f"no space left on {path}'s device")
    why = exc.strerror or str(exc) or exc.__class__.__name__
    return WriteError(exc.errno, f"could not write {path}: {why}")


def atomic_write(path, write) -> Path:
    """The one way cuco-bench writes a file: ``write(tmp)`` writes a temporary file beside ``path``, which
    is flushed to disk and renamed onto ``path``, so a reader sees the old file or the new one, never a
    part. A symbolic link stays a link: its target is replaced. A character device or a FIFO
    (``--out /dev/null``, a pipe) stays what it is and gets the bytes as a stream (:func:`output_target`).
    On failure the temporary file is removed; an ``OSError`` (a full disk, no permission, a folder
    of that name) becomes a one-line :class:`WriteError` naming ``path``, and so does the
    ``RuntimeError`` of torch's own file writer (``torch.save`` to a file name on a full disk).
    Returns ``path``."""
    path = Path(path)
    target, stream = output_target(path)
    if stream:
        _write_stream(path, write)
        return path
    tmp = _tmp_path(target)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        if target.is_dir():
            raise IsADirectoryError(errno.EISDIR, "it is a directory")
        write(tmp)
        fd = os.open(tmp, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, target)
    except OSError as exc:
        remove_quietly(tmp)
        raise write_error(path, exc) from None
    except RuntimeError as exc:
        remove_quietly(tmp)
        if not _is_torch_write_failure(exc):
            raise
        raise write_error(path, _torch_os_error(path, exc)) from None
    except BaseException:
        remove_quietly(tmp)
        raise
    return path


# what an output name may not be: the kinds of file a write can neither replace nor stream into
REFUSED_OUTPUTS = {stat.S_IFSOCK: "socket", stat.S_IFBLK: "block device"}


def output_target(path: Path) -> tuple[Path, bool]:
    """Where a write to ``path`` goes: ``(file, False)`` for a regular file or a new name, ``file`` being
    the path itself or, for a symbolic link (dangling or not), the file it points to, so that the link
    stays; ``(path, True)`` for a character device or a FIFO, which take the bytes as a stream and stay
    what they are. A socket or a block device is refused with a one-line :class:`WriteError`."""
    path = Path(path)
    try:
        mode = os.stat(path).st_mode
    except (FileNotFoundError, NotADirectoryError):
        mode = None  # a new name, or a link to one
    except OSError as exc:
        raise write_error(path, exc) from None
    if mode is not None:
        if stat.S_ISCHR(mode) or stat.S_ISFIFO(mode):
            return path, True
        kind = REFUSED_OUTPUTS.get(stat.S_IFMT(mode))
        if kind:
            raise WriteError(errno.EINVAL, f"will not write {path}: it is a {kind}; give the name of a regular file")
    return (Path(os.path.realpath(path)) if path.is_symlink() else path), False


def _write_stream(path: Path, write) -> None:
    """``write`` a temporary file in the system's temporary folder, then copy it into the character device
    or FIFO ``path``: a writer that seeks (``torch.save``'s zip file) cannot write a stream itself."""
    fd, tmp = tempfile.mkstemp(prefix="cuco-bench-", suffix=".tmp")
    os.close(fd)
    try:
        write(Path(tmp))
        with open(tmp, "rb") as src, open(path, "wb") as dst:
            shutil.copyfileobj(src, dst)
    except OSError as exc:
        raise write_error(path, exc) from None
    except RuntimeError as exc:
        if not _is_torch_write_failure(exc):
            raise
        raise write_error(path, _torch_os_error(Path(tmp), exc)) from None
    finally:
        remove_quietly(Path(tmp))


def _tmp_path(path: Path) -> Path:
    """The temporary file :func:`atomic_write` writes ``path`` through."""
    return path.with_name(f".{path.name}.{os.getpid()}.tmp")


def check_writable(path, probe_bytes: int = 4096) -> Path:
    """``path`` if a file can be written there now: ``probe_bytes`` written (and flushed to disk) to the
    temporary file :func:`atomic_write` would write it through, then removed; a one-line
    :class:`WriteError` naming ``path`` if not (a full disk, no permission, a read-only file system).
    A character device or a FIFO passes unprobed (a probe would send it bytes).
    For a command that would otherwise learn it only after its work (``cuco-bench train --out``)."""
    path = Path(path)
    target, stream = output_target(path)
    if stream:
        return path
    tmp = _tmp_path(target)
    try:
        with open(tmp, "wb") as f:
            f.write(b"\0" * probe_bytes)
            f.flush()
            os.fsync(f.fileno())
    except OSError as exc:
        raise write_error(path, exc) from None
    finally:
        remove_quietly(tmp)
    return path


# what torch's C++ file writer (caffe2's inline_container, a std::ostream) says when a write fails
TORCH_WRITE_FAILURES = ("PytorchStreamWriter", "inline_container", "iostream error", "file write failed")


def _is_torch_write_failure(exc: RuntimeError) -> bool:
    return any(s in str(exc) for s in TORCH_WRITE_FAILURES)


def _torch_os_error(path: Path, exc: RuntimeError) -> OSError:
    """The ``OSError`` behind torch's writer's ``RuntimeError``: no space left if the disk is full, else
    the writer's own first line."""
    try:
        st = os.statvfs(path.parent)
        full = st.f_bavail == 0 or st.f_favail == 0
    except (OSError, AttributeError):
        full = False
    if full:
        return OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    first = str(exc).strip().splitlines()[0] if str(exc).strip() else exc.__class__.__name__
    return OSError(errno.EIO, f"torch could not write the file, is its disk full? ({first})")


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (:func:`atomic_write`)."""

    def write(tmp):
        with open(tmp, "wb") as f:
            f.write(data)

    atomic_write(path, write)


def remove_quietly(path) -> None:
    try:
        os.unlink(path)
    except OSError:
        pass


def atomic_write_json(path: Path, obj) -> None:
    atomic_write_bytes(path, (json.dumps(jsonable(obj), indent=1) + "\n").encode())


def jsonable(x):
    if isinstance(x, dict):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, (np.floating,)):
        return float(x)
    if isinstance(x, float) and not np.isfinite(x):
        return None
    return x


def check_output_file(path, what: str = "output file") -> Path:
    """``path`` as a ``Path`` if a file can be written there: a one-line ``ValueError`` naming it if it
    is a directory, or if its folder is a file."""
    path = Path(path)
    if path.is_dir():
        raise UserError(f"{what} {str(path)!r} is a directory; give a file name, e.g. {str(path / 'out')!r}")
    for parent in path.parents:
        if parent.exists():
            if not parent.is_dir():
                raise UserError(f"{what} {str(path)!r}: {str(parent)!r} is a file, not a folder")
            break
    return path
