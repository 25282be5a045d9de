"""One window per counter and package: a lock file that holds the owner's process id.

Pure Python. ``counts-<counter>.lock`` beside the counts file holds, as JSON, the
``pid``, the ``host`` and the process's start time (``proc_start``, from
``/proc/<pid>/stat`` where there is one) of the process that has the session open. It
is created with ``O_CREAT | O_EXCL``, so of two processes that try at once exactly one
gets it. A lock whose process is gone (killed, crashed) is stale: it is detected and
cleared by the next opening. The start time tells a live owner from a new process that
got the same pid after the owner died. A lock written on another host cannot be checked
from here and is taken as held; the message says which host and file, so a counter
who knows that window is closed can remove the file. Locks are per counter: other
counters count the same package at the same time.
"""

from __future__ import annotations

import json
import os
import socket
from pathlib import Path

from ctem.errors import UserError

#: Version tag written into the lock file.
LOCK_FORMAT = "ctem-counting-lock/1"


def lock_path(directory, counter) -> Path:
    """Path of the lock of `counter` in `directory`: ``counts-<counter>.lock``."""
    from counting.session import validate_counter_name

    return Path(directory) / f"counts-{validate_counter_name(counter)}.lock"


def _proc_start(pid):
    """Start time of process `pid` in clock ticks since boot (Linux), or ``None``."""
    try:
        stat = Path(f"/proc/{int(pid)}/stat").read_text()
    except (OSError, ValueError):
        return None
    # Field 22 (starttime); the command name (field 2) may hold spaces, so split after ')'.
    return int(stat.rsplit(")", 1)[1].split()[19])


def _alive(pid) -> bool:
    try:
        os.kill(int(pid), 0)
    except ProcessLookupError:
        return False
    except PermissionError:        # exists, owned by another user
        return True
    except (OverflowError, ValueError):
        return False
    return True


def _owner_text(info):
    return json.dumps({"format": LOCK_FORMAT, "pid": info["pid"], "host": info["host"],
                       "proc_start": info["proc_start"]}) + "\n"


def _me():
    return {"pid": os.getpid(), "host": socket.gethostname(), "proc_start": _proc_start(os.getpid())}


def read_lock(path):
    """The owner recorded in the lock file at `path` (dict), ``{}`` if unreadable, ``None`` if absent."""
    try:
        text = Path(path).read_text()
    except FileNotFoundError:
        return None
    except OSError:
        return {}
    try:
        info = json.loads(text)
        return info if isinstance(info, dict) else {}
    except ValueError:
        return {}


def holder(path):
    """The live owner of the lock at `path` (dict with ``pid``, ``host``), or ``None``.

    ``None`` when there is no lock or the lock is stale: written on this host by a
    process that no longer runs (or whose pid now belongs to a process started later),
    by this process without a :class:`SessionLock` that still holds it, or unreadable
    (a lock written half by a killed process).
    """
    info = read_lock(path)
    if not info or "pid" not in info:
        return None
    if info.get("host") != socket.gethostname():
        return info
    if info["pid"] == os.getpid():
        return info if _held_here(path) else None    # ours only while a session holds it
    if not _alive(info["pid"]):
        return None
    start = info.get("proc_start")
    if start is not None and _proc_start(info["pid"]) not in (None, start):
        return None      # the pid was reused by a newer process
    return info


def _refusal(path, counter, info):
    where = "this computer" if info.get("host") == socket.gethostname() else f"host {info.get('host')}"
    return UserError(
        f"counter: {counter} already has this package open in another window (pid "
        f"{info.get('pid')} on {where}); close that window first, or count under another "
        f"name (lock file {path})")


def check_unlocked(directory, counter) -> None:
    """Raise :class:`UserError` if a live process holds the lock of `counter` in `directory`."""
    path = lock_path(directory, counter)
    info = holder(path)
    if info is not None:
        raise _refusal(path, counter, info)


_HELD: set[str] = set()


def _held_here(path) -> bool:
    return str(Path(path).resolve()) in _HELD


class SessionLock:
    """The lock of one counter on one package folder, held until :meth:`release`.

    Parameters
    ----------
    directory : path-like
        The folder of the counts file.
    counter : str
        The counter's name.

    Raises
    ------
    UserError
        Another live process, or another window of this process, holds the lock.
    """

    def __init__(self, directory, counter):
        self.path = lock_path(directory, counter)
        self.counter = counter
        self.cleared_stale = False
        self._acquire()

    def _acquire(self):
        me = _me()
        for _attempt in range(3):
            try:
                fd = os.open(self.path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
            except FileExistsError:
                info = holder(self.path)
                if info is not None:
                    raise _refusal(self.path, self.counter, info) from None
                # Stale: its owner is gone. Remove it and try again (another process
                # clearing it at the same moment is fine: O_EXCL picks one winner).
                try:
                    os.unlink(self.path)
                except FileNotFoundError:
                    pass
                self.cleared_stale = True
                continue
            with os.fdopen(fd, "w") as fh:
                fh.write(_owner_text(me))
                fh.flush()
                os.fsync(fh.fileno())
            _HELD.add(str(self.path.resolve()))
            self._me = me
            return
        raise UserError(f"counter: could not take the lock {self.path}; another process keeps "
                        "creating it")

    @property
    def held(self) -> bool:
        """Whether this object still holds the lock."""
        return str(self.path.resolve()) in _HELD

    def release(self) -> None:
        """Remove the lock file if it is still ours (idempotent)."""
        key = str(self.path.resolve())
        if key not in _HELD:
            return
        _HELD.discard(key)
        info = read_lock(self.path)
        if info and info.get("pid") == self._me["pid"] and info.get("host") == self._me["host"]:
            try:
                os.unlink(self.path)
            except FileNotFoundError:
                pass


__all__ = ["LOCK_FORMAT", "lock_path", "read_lock", "holder", "check_unlocked", "SessionLock"]
