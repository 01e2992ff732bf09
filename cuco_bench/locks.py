"""The run directories' locks: one runner at a time per run, released by the kernel however the runner dies."""

from __future__ import annotations

import errno
import os
import socket
import time
from pathlib import Path

from .atomic import remove_quietly, write_error


class LockedError(RuntimeError):
    pass


def lock_is_stale(holder: str) -> bool:
    """Whether a lock's content ``"<host> <pid>"`` names no live runner: empty or unparseable, or a
    process of this host that is not running. Another host's runner is taken as alive."""
    host, _, pid = holder.partition(" ")
    if not host or not pid.strip().isdigit() or len(holder.split()) != 2:
        return True
    if host != socket.gethostname():
        return False
    return int(pid) <= 0 or not process_alive(int(pid))


def flock_nowait(fd) -> bool | None:
    """Take an exclusive ``flock`` on ``fd`` without waiting: True, False (another process holds one),
    or None where the file system (or the platform) has no such locks."""
    try:
        import fcntl  # (not on every platform: without it, no flock)
    except ImportError:
        return None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        return True
    except BlockingIOError:
        return False
    except OSError as exc:
        if exc.errno in (errno.ENOLCK, errno.EOPNOTSUPP, errno.EINVAL, errno.ENOSYS):
            return None
        raise


def read_fd(fd) -> str:
    return os.pread(fd, 4096, 0).decode(errors="replace").strip()


def same_file(fd, path) -> bool:
    """Whether ``path`` still names the file open as ``fd``."""
    try:
        st = os.stat(path)
    except FileNotFoundError:
        return False
    here = os.fstat(fd)
    return (st.st_dev, st.st_ino) == (here.st_dev, here.st_ino)


def process_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except (ProcessLookupError, OverflowError):
        return False
    except PermissionError:
        return True
    return True


class DirLock:
    """The lock of one run directory ``path``: the file ``path/.lock``."""

    def __init__(self, path):
        self.path = Path(path)
        self._lock_file = None

    def acquire(self) -> None:
        """Take the run's lock, or raise :class:`LockedError` naming the runner that holds it.

        The lock is the file ``.lock``, holding ``"<host> <pid>"`` of its runner, and an exclusive
        ``flock`` on that file, held by the runner for as long as it works on the run: the kernel
        releases it when the runner dies, however it dies. The file appears with its content at once
        (a hard link of a written, already locked file), so nobody sees a half-written lock.

        A lock whose owner is gone is reclaimed: one whose ``flock`` nobody holds and that names no live
        process of this host (a process of this host that no longer runs, or an empty or unreadable
        file). The reclaim takes the old file's ``flock`` first and then renames its own locked file
        onto it, so it can never remove a lock another runner has just taken. A lock naming a live
        process (a runner from before these locks) or another host is taken as held (another host's
        process cannot be checked from here)."""
        lock = self.path / ".lock"
        me = f"{socket.gethostname()} {os.getpid()}"
        tmp = self.path / f".lock.{os.getpid()}.tmp"
        mine = None
        try:
            self.path.mkdir(parents=True, exist_ok=True)
            with open(tmp, "wb") as f:
                f.write(me.encode())
            mine = open(tmp, "rb+")
            locking = flock_nowait(mine.fileno())  # (a file system without flock: the content alone decides)
            for _ in range(20):
                try:
                    os.link(tmp, lock)
                    self._lock_file, mine = mine, None
                    return
                except FileExistsError:
                    pass
                try:
                    fd = os.open(lock, os.O_RDWR)
                except FileNotFoundError:
                    continue  # released meanwhile: try again
                try:
                    if locking and not flock_nowait(fd):  # a live runner holds it
                        raise LockedError(self._locked_message(lock))
                    holder = read_fd(fd)
                    if not lock_is_stale(holder):
                        raise LockedError(self._locked_message(lock, holder))
                    if not same_file(fd, lock):
                        continue  # another runner replaced it meanwhile: look again
                    os.replace(tmp, lock)  # ours, with its content, in one step
                    self._lock_file, mine = mine, None
                    return
                finally:
                    os.close(fd)
        except OSError as exc:
            raise write_error(lock, exc) from None
        finally:
            if mine is not None:  # not taken
                mine.close()
            remove_quietly(tmp)  # (taken: the lock is its hard link, or it was renamed onto the lock)
        raise LockedError(f"could not lock run {self.path}")

    def _locked_message(self, lock, holder=None) -> str:
        if holder is None:  # held: its runner may be writing its name (reclaiming a stale lock) right now
            for _ in range(200):
                try:
                    holder = lock.read_text(errors="replace").strip()
                except OSError:
                    holder = ""
                if not lock_is_stale(holder):
                    break
                time.sleep(0.001)
        return (
            f"run {self.path} is in use by another runner ({holder or 'unknown'}); "
            f"wait for it, or delete {lock} if that runner is gone"
        )

    def release(self) -> None:
        """Release the lock this DirLock took (the file goes while its ``flock`` is still held)."""
        lock = self.path / ".lock"
        mine, self._lock_file = self._lock_file, None
        if mine is None:
            lock.unlink(missing_ok=True)
            return
        try:
            if same_file(mine.fileno(), lock):
                lock.unlink(missing_ok=True)
        finally:
            mine.close()
