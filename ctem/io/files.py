"""Files written safely: atomic writes, figures, output paths, run-directory checks.

Owns the one atomic writer (temporary file, fsync, rename; the umask's mode; one-line
errors for a full or read-only disk), the PNG writer, the checks that an output path
destroys nothing (an input, a run directory's files), and the two facts about run
directories that every reader needs: which files hold a truth, and whether the run is
complete (``run.json`` with ``"complete": true``, written last).
"""

from __future__ import annotations

import contextlib
import errno
import io as _io
import json
import os
import shutil
import tempfile
from pathlib import Path

from ctem.errors import UserError


#: The truth files a run directory may hold: the CSV of interfaces.md, or its Parquet twin.
TRUTH_FILES = ("truth.csv", "truth.parquet")


#: OSError numbers that mean "this file cannot be written here" (user-fixable), and the
#: words a one-line error uses for them.
_WRITE_ERRORS = {
    errno.ENOSPC: "disk full", errno.EDQUOT: "disk quota exceeded", errno.EROFS: "read-only file system",
    errno.EACCES: "permission denied", errno.EPERM: "permission denied", errno.EISDIR: "is a folder",
    errno.ENOTDIR: "a parent is not a folder", errno.EEXIST: "a parent is not a folder",
    errno.ENAMETOOLONG: "name too long", errno.EFBIG: "file too large", errno.EIO: "input/output error",
}


def current_umask() -> int:
    """The process's file-mode creation mask, read without changing it when possible.

    Linux shows it in ``/proc/self/status`` (thread-safe); elsewhere it is read by
    setting and restoring it with ``os.umask``.
    """
    try:
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def write_error(path, exc: OSError) -> UserError:
    """A one-line :class:`UserError` for an OSError met writing `path`, e.g. "disk full
    writing out/truth.csv"; an errno not in the user-fixable list is re-raised as is."""
    words = _WRITE_ERRORS.get(exc.errno)
    if words is None:
        raise exc
    return UserError(f"{words} writing {path}" + ("; earlier files are intact" if exc.errno in
                                                  (errno.ENOSPC, errno.EDQUOT) else ""))


@contextlib.contextmanager
def atomic_writer(path):
    """Open `path` for writing atomically; yields a binary file object.

    What is written goes to a temporary file in the same folder (``.NAME.XXXX.tmp``),
    which is flushed, fsynced and renamed over `path` (``os.replace``) when the block
    ends without an error; otherwise it is removed and an earlier `path` is left as it
    was. A reader sees the old file or the new one, never a partial one, even if the
    process is killed mid-write; a killed writer's temporary is removed by the next
    writer of a run directory. Large tables are streamed through it in chunks, so the
    whole file never sits in memory.

    The file gets the mode a plain ``open`` would give (``0o666`` less the umask), not
    the ``0o600`` of a temporary file. A full disk, a read-only or forbidden folder
    raise a one-line :class:`UserError` naming `path` (:func:`write_error`).
    """
    path = Path(path)
    tmp = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
        with os.fdopen(fd, "wb") as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o666 & ~current_umask())
        os.replace(tmp, path)
        tmp = None
    except OSError as exc:
        raise write_error(path, exc) from None
    finally:
        if tmp is not None:
            try:
                os.unlink(tmp)
            except OSError:
                pass
    try:  # make the rename itself durable
        dfd = os.open(path.parent, os.O_RDONLY)
        try:
            os.fsync(dfd)
        finally:
            os.close(dfd)
    except OSError:
        pass


def atomic_write_bytes(path, data: bytes) -> None:
    """Write `data` to `path` atomically (:func:`atomic_writer`)."""
    with atomic_writer(path) as fh:
        fh.write(data)


def atomic_write_text(path, text: str) -> None:
    """Write `text` (UTF-8) to `path` atomically (see :func:`atomic_write_bytes`)."""
    atomic_write_bytes(path, text.encode("utf-8"))


def save_figure(fig, path, *, dpi: int) -> Path:
    """Lay out a matplotlib figure, write it as PNG at `path` (folders made, atomically) and
    close it. The name is used as given (no ``.png`` is added).

    No "Software" stamp in the PNG, so that the same figure gives the same bytes whatever
    the matplotlib version. Returns the path.
    """
    import matplotlib.pyplot as plt  # heavy, and only where a figure is drawn

    path = Path(path)
    buf = _io.BytesIO()
    try:
        fig.tight_layout()
        fig.savefig(buf, format="png", dpi=dpi, metadata={"Software": None})
    finally:
        plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())
    return path


def require_complete_run(run_dir) -> dict:
    """Refuse a run directory whose writer did not finish; return its ``run.json``.

    A run is complete when ``run.json`` exists, parses as a JSON object and has
    ``"complete": true``: the run writer writes it last, atomically, so a run killed
    mid-write (or one still being written) has none.

    Raises
    ------
    UserError
        ``"RUN is incomplete (no run.json): rerun with --resume or --overwrite"`` and the
        like, one line.
    """
    run_dir = Path(run_dir)
    hint = "rerun with --resume or --overwrite"
    path = run_dir / "run.json"
    if not path.is_file():
        raise UserError(f"{run_dir} is incomplete (no run.json): {hint}")
    try:
        summary = json.loads(path.read_bytes().decode("utf-8"))
    except (OSError, UnicodeDecodeError, ValueError):
        raise UserError(f"{run_dir} is incomplete (run.json is not valid JSON): {hint}") from None
    if not isinstance(summary, dict) or summary.get("complete") is not True:
        raise UserError(f"{run_dir} is incomplete (run.json lacks \"complete\": true): {hint}")
    return summary


def _same_file(a: Path, b: Path) -> bool:
    try:
        return a.resolve() == b.resolve() or (a.exists() and b.exists() and os.path.samefile(a, b))
    except (OSError, RuntimeError, ValueError):
        return False


def _inside_run(path: Path):
    """The run directory that holds `path` (its folder or any folder above), else None."""
    for folder in path.resolve().parents:
        if any((folder / t).is_file() for t in TRUTH_FILES) or (folder / "config.toml").is_file() and (
                (folder / "surface.json").is_file() or (folder / "run.json").is_file()):
            return folder
    return None


def _check_writable_parent(path: Path, what: str) -> None:
    """The nearest existing folder above `path` must be a writable folder."""
    parent = path.parent
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if not parent.is_dir():
        raise UserError(f"{what}: {path} cannot be written ({parent} is not a folder)")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise UserError(f"{what}: {path} cannot be written ({parent} is not writable)")


def check_output_file(path, *, inputs=(), what: str = "out") -> Path:
    """Refuse an output file path that would destroy something; return it as a Path.

    Refused: an existing folder; one of the command's `inputs` (same file after
    resolving links); a path inside a run directory (a folder, or a folder above,
    holding ``truth.csv``, or ``config.toml`` with ``surface.json`` or ``run.json``):
    a run's files are its writer's only; a path whose nearest existing parent is not a
    writable folder. `what` names the parameter in the message (the command layer shows
    it as its flag).
    """
    path = Path(path)
    try:
        is_dir = path.is_dir()
        is_input = any(_same_file(path, Path(given)) for given in inputs)
        run = _inside_run(path)
    except (OSError, ValueError, RuntimeError) as exc:  # NUL byte, loop of links
        raise UserError(f"{what}: {path} is not a usable path ({exc.__class__.__name__})") from None
    if is_dir:
        raise UserError(f"{what}: {path} is a folder; give a file name")
    if is_input:
        raise UserError(f"{what}: {path} is also an input; write to another file")
    if run is not None:
        raise UserError(f"{what}: {path} lies inside the run directory {run}; write outside it")
    _check_writable_parent(path, what)
    return path


def check_output_dir(path, *, what: str = "out") -> Path:
    """Refuse an output folder that is an existing file, lies inside a run directory or
    cannot be made (nearest existing parent not a writable folder); return it as a Path."""
    path = Path(path)
    try:
        is_file = path.exists() and not path.is_dir()
        run = _inside_run(path / "_")
    except (OSError, ValueError, RuntimeError) as exc:
        raise UserError(f"{what}: {path} is not a usable path ({exc.__class__.__name__})") from None
    if is_file:
        raise UserError(f"{what}: {path} is a file, not a folder")
    if run is not None:
        raise UserError(f"{what}: {path} lies inside the run directory {run}; write outside it")
    _check_writable_parent(path / "_", what)
    return path


def prepare_output_folder(out, *, ours, overwrite: bool, keep: bool = False, hint: str) -> Path:
    """A new or empty output folder of a command that writes several things into it.

    Refuses (one line) a path that is a file, and a non-empty folder unless `overwrite`
    (its entries for which ``ours(name)`` is true are removed; anything else is refused)
    or `keep` (it is used as it is, e.g. to resume). `hint` ends the "not empty" message.
    """
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise UserError(f"out_dir: {out} is a file, not a folder")
    entries = sorted(os.listdir(out)) if out.is_dir() else []
    if entries and not (overwrite or keep):
        raise UserError(f"out_dir: {out} is not empty; {hint}")
    if overwrite:
        foreign = [e for e in entries if not ours(e)]
        if foreign:
            raise UserError(f"overwrite: {out} holds {foreign[0]!r}, which this command does not write; refusing")
        for e in entries:
            shutil.rmtree(out / e) if (out / e).is_dir() else (out / e).unlink()
    out.mkdir(parents=True, exist_ok=True)
    return out


def looks_like_run_directory(path) -> bool:
    """True if `path` is an engine run directory (it holds a truth file or config.toml).

    A counting package must not be one: a counter must never see the truth.
    """
    path = Path(path)
    if path.is_file():
        path = path.parent
    return any((path / t).exists() for t in TRUTH_FILES) or (path / "config.toml").exists()
