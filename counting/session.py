"""State of one counting session: one counter's marks on one surface, never lost.

Pure Python: importable without Qt or napari. Owns the marks, the gestures' effect on
them (add, move, resize, set confidence or class, delete), the undo/redo stack (kept
across sittings), the counting area, the autosave after every change, resuming an
earlier session with the counter's settings, the one-window lock
(:mod:`counting.lock`) and the time spent. It owns no display code; the file formats
belong to :mod:`ctem.io` (counts CSV, atomic writes) and :mod:`counting.io`
(packages, craterstats export).

Conventions
-----------
Positions are physical, in metres: pixel ``(row, col)`` has its centre at
``x_m = col * pixel_size_m``, ``y_m = row * pixel_size_m`` (interfaces.md). Every
method takes x before y. On a periodic surface every centre is wrapped into
``[0, side)`` and distances are minimum-image distances. ``diameter_m`` is the
rim-to-rim diameter of the mark.

Files (beside the package, written atomically after every change)
------------------------------------------------------------------
``counts-<counter>.csv``
    The counts table of interfaces.md: ``mark_id, surface_id, x_m, y_m, diameter_m,
    counter, created_utc`` plus the optional ``confidence`` (empty when not given),
    ``modified_utc`` and the extra column ``crater_class`` (one of
    :data:`CRATER_CLASSES`, empty when not given).
``counts-<counter>.session.json``
    ``counter``, ``surface_id``, ``time_spent_s`` (active time, see
    :class:`CountingSession`), ``num_marks``, ``started_utc``, ``last_saved_utc``,
    ``num_openings``, ``format``; ``area_polygon_m`` (the counting area's vertices
    ``[x_m, y_m]``, or ``null`` for the whole surface); ``ui`` (the counter's view and
    settings, kept for the widget, see :meth:`CountingSession.set_ui_state`); and
    ``history`` (the last :data:`SAVED_HISTORY_STEPS` undo and redo steps with a digest
    of the marks they apply to).
``counts-<counter>.lock``
    Present while a session is open (:mod:`counting.lock`).
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import json
import math
import re
import threading
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np

from ctem import io as ctem_io
from ctem.io import SurfaceMeta
from counting.geometry import points_in_polygon, polygon_area_m2
from counting.lock import SessionLock
from ctem.catalog import CLASS_COLUMN, COUNTS_COLUMNS, COUNTS_OPTIONAL, CRATER_CLASSES
from ctem.errors import UserError

#: Version tag written into the session sidecar (2: area, ui settings, undo history).
SESSION_FORMAT = "ctem-counting-session/2"


#: How many undo (and redo) steps the sidecar keeps for the next sitting. Each step is
#: two marks of JSON (~300 bytes), so 500 steps keep the sidecar near 150 kB and its
#: write under a few milliseconds.
SAVED_HISTORY_STEPS = 500

#: Smallest countable crater when ``surface.json`` does not give one, in pixels across.
#: 10 px follows the original CTEM's ``SMALLESTCOUNTABLE = 10`` (pixels a crater must
#: cover before it is measured at all; ../shared/ctem-as-coded.md, constants table),
#: used here as a diameter, the usual rule of thumb for what a DEM resolves.
DEFAULT_SMALLEST_COUNTED_PX = 10.0

#: A gap between two actions longer than this is counted as this long when adding up
#: the time spent [s]: a counter who leaves the window open over lunch has not
#: been counting.
DEFAULT_IDLE_LIMIT_S = 300.0

_COUNTER_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")
_OPTIONAL_COLUMNS = tuple(c.name for c in COUNTS_OPTIONAL)


def validate_counter_name(counter) -> str:
    """Return `counter` if it is a valid counter name, else raise :class:`UserError`.

    A name is 1-64 characters, letters, digits, ``_``, ``.`` and ``-``, starting with a
    letter or digit, so that ``counts-<counter>.csv`` is a safe file name everywhere.

    Examples
    --------
    >>> validate_counter_name("alice_2")
    'alice_2'
    """
    if not isinstance(counter, str) or not _COUNTER_RE.match(counter):
        raise UserError(
            "counter: a name is required, 1-64 characters from letters, digits, '_', '.', '-' "
            f"(got {counter!r})"
        )
    return counter


def counts_path(directory, counter) -> Path:
    """Path of the counts file of `counter` in `directory`: ``counts-<counter>.csv``."""
    return Path(directory) / f"counts-{validate_counter_name(counter)}.csv"


def session_path(directory, counter) -> Path:
    """Path of the session sidecar of `counter`: ``counts-<counter>.session.json``."""
    return Path(directory) / f"counts-{validate_counter_name(counter)}.session.json"


def utc_now_iso() -> str:
    """Current UTC time as ISO 8601 with milliseconds and a ``Z``, e.g. ``2024-05-01T12:00:00.000Z``."""
    now = _dt.datetime.now(_dt.timezone.utc)
    return now.strftime("%Y-%m-%dT%H:%M:%S.") + f"{now.microsecond // 1000:03d}Z"


def min_countable_diameter_m(surface) -> float:
    """Smallest countable diameter [m] of `surface` (a :class:`ctem.io.SurfaceMeta`): its
    ``smallest_counted_diameter_m`` from ``surface.json``, else
    :data:`DEFAULT_SMALLEST_COUNTED_PX` pixels.

    Examples
    --------
    >>> min_countable_diameter_m(SurfaceMeta(surface_id="s", pixel_size_m=2.0, shape=(8, 8)))
    20.0
    """
    if surface.smallest_counted_diameter_m is not None:
        return float(surface.smallest_counted_diameter_m)
    return DEFAULT_SMALLEST_COUNTED_PX * surface.pixel_size_m


@dataclass(frozen=True, kw_only=True)
class Mark:
    """One crater marked by a counter (one row of the counts table)."""

    mark_id: int
    """Identity within the counts file, 1, 2, ...; never reused within a session."""
    x_m: float
    """Centre x (column direction) [m]."""
    y_m: float
    """Centre y (row direction) [m]."""
    diameter_m: float
    """Marked rim-to-rim diameter [m]."""
    confidence: float | None
    """Counter's confidence in [0, 1] [dimensionless], or ``None`` if not given."""
    crater_class: str | None = None
    """One of :data:`CRATER_CLASSES`, or ``None`` if not given."""
    created_utc: str
    """ISO 8601 UTC time the mark was made."""
    modified_utc: str
    """ISO 8601 UTC time of its last change."""


class CountingSession:
    """The marks one counter made on one surface, with undo/redo and autosave.

    Every change (add, move, resize, confidence, class, delete, undo, redo, counting
    area) is written at once to ``counts-<counter>.csv`` and its session sidecar, each
    atomically (temporary file, flush, fsync, rename; :func:`ctem.io.atomic_write_text`),
    so a process killed at any moment leaves the last completed change on disk. Use
    :meth:`open` to start or resume a session; it takes the counter's lock
    (:class:`counting.lock.SessionLock`), which :meth:`close` gives back.

    Time spent is the sum of the gaps between consecutive actions since the session
    was opened, each gap capped at `idle_limit_s`, added to the time recorded by
    earlier sessions.

    Parameters
    ----------
    surface : ctem.io.SurfaceMeta or dict
        The counted surface (its ``surface.json``; a dict is read with
        :meth:`SurfaceMeta.from_dict`).
    counter : str
        Counter's name (see :func:`validate_counter_name`).
    directory : path-like
        Folder the counts file goes to (beside the package's ``dem.tif``).
    clock : callable, keyword-only
        Monotonic clock in seconds (``time.monotonic``); injectable for tests.
    idle_limit_s : float, keyword-only
        Cap on one gap between actions when adding up the time spent [s].
    sidecar_in_background : bool, keyword-only
        Write the session sidecar on a background thread (:class:`LatestTextWriter`),
        so that a change returns once its counts file is on disk; the sidecar follows
        within milliseconds, atomically, and :meth:`flush` or :meth:`close` wait for
        it. The counts file is always written before a change returns. Default: both
        files before returning.
    """

    def __init__(self, surface, counter, directory, *, clock=time.monotonic,
                 idle_limit_s=DEFAULT_IDLE_LIMIT_S, sidecar_in_background=False):
        self.surface = SurfaceMeta.from_dict(surface, where="surface")
        self.counter = validate_counter_name(counter)
        self.directory = Path(directory)
        self.counts_path = counts_path(self.directory, self.counter)
        self.session_path = session_path(self.directory, self.counter)
        if not idle_limit_s > 0:
            raise UserError(f"idle_limit_s: must be > 0 (got {idle_limit_s!r})")
        self._clock = clock
        self._idle_limit_s = float(idle_limit_s)
        self._marks: dict[int, Mark] = {}
        self._next_id = 1
        self._undo: list[tuple[Mark | None, Mark | None]] = []
        self._redo: list[tuple[Mark | None, Mark | None]] = []
        self._time_before_s = 0.0
        self._time_now_s = 0.0
        self._last_action = clock()
        self._started_utc = utc_now_iso()
        self._num_openings = 1
        self._area_polygon_m: tuple[tuple[float, float], ...] | None = None
        self._ui: dict = {}
        self._lock: SessionLock | None = None
        self._sidecar_writer = LatestTextWriter(self.session_path) if sidecar_in_background else None
        self._line_cache: dict[int, tuple[Mark, str, str]] = {}
        self._step_cache: dict[int, tuple[tuple, str]] = {}
        self.history_note = ""
        """Why the undo history of an earlier sitting was not restored ("" if it was, or none)."""

    # ------------------------------------------------------------------ opening
    @classmethod
    def open(cls, surface, counter, directory, *, clock=time.monotonic,
             idle_limit_s=DEFAULT_IDLE_LIMIT_S, lock=True, sidecar_in_background=False):
        """Start a new session, or resume the one saved in `directory` for `counter`.

        A new session writes an empty counts file at once, so the file exists from
        the first moment. A resumed session reloads every mark, the counting area, the
        counter's settings (:attr:`ui_state`) and the undo history, continues the mark
        ids and adds to the recorded time spent.

        Parameters
        ----------
        lock : bool, keyword-only
            Take the counter's lock (``counts-<counter>.lock``), so that no second
            window or process writes the same counts file; :meth:`close` releases it.

        Raises
        ------
        UserError
            Bad counter name; the counter's lock held by a live process (or another
            window of this one); an existing counts file that does not parse, belongs to
            another surface or counter; an unreadable session sidecar.
        """
        session = cls(surface, counter, directory, clock=clock, idle_limit_s=idle_limit_s,
                      sidecar_in_background=sidecar_in_background)
        if lock:
            session._lock = SessionLock(session.directory, session.counter)
        try:
            if session.counts_path.exists():
                session._load()
            session._save()
        except BaseException:
            session._stop_writer()
            session.release_lock()
            raise
        return session

    def _load(self):
        table = ctem_io.read_counts(self.counts_path)
        path = self.counts_path
        if len(table):
            surfaces = sorted(set(table["surface_id"]))
            if surfaces != [self.surface.surface_id]:
                raise UserError(
                    f"counts: {path} belongs to surface_id {', '.join(surfaces)}, not "
                    f"{self.surface.surface_id}; move it away or open the right package"
                )
            counters = sorted(set(table["counter"]))
            if counters != [self.counter]:
                raise UserError(f"counts: {path} holds marks of counter {', '.join(counters)}, "
                                f"not {self.counter}")
        for row in table.itertuples(index=False):
            conf = getattr(row, "confidence", None)
            conf = None if conf is None or _isnan(conf) else float(conf)
            if conf is not None and not 0.0 <= conf <= 1.0:
                raise UserError(f"counts: {path} column confidence must be in [0, 1] "
                                f"(mark_id {row.mark_id}: {conf})")
            cls_ = getattr(row, CLASS_COLUMN, None)
            cls_ = None if cls_ is None or _isnan(cls_) or str(cls_) == "" else str(cls_)
            if cls_ is not None and cls_ not in CRATER_CLASSES:
                raise UserError(f"counts: {path} column {CLASS_COLUMN} must be one of "
                                f"{', '.join(CRATER_CLASSES)} or empty (mark_id {row.mark_id}: {cls_!r})")
            modified = getattr(row, "modified_utc", None)
            mark = Mark(
                mark_id=int(row.mark_id), x_m=float(row.x_m), y_m=float(row.y_m),
                diameter_m=float(row.diameter_m), confidence=conf, crater_class=cls_,
                created_utc=str(row.created_utc),
                modified_utc=str(row.created_utc) if modified is None or _isnan(modified)
                else str(modified),
            )
            self._marks[mark.mark_id] = mark
        self._next_id = max(self._marks, default=0) + 1
        if self.session_path.exists():
            try:
                info = json.loads(self.session_path.read_text())
                self._time_before_s = float(info["time_spent_s"])
                self._started_utc = str(info["started_utc"])
                self._num_openings = int(info.get("num_openings", 1)) + 1
                polygon = info.get("area_polygon_m")
                ui = info.get("ui", {})
                history = info.get("history")
            except (ValueError, KeyError, TypeError) as exc:
                raise UserError(f"session: {self.session_path} is not a valid session file "
                                f"({exc.__class__.__name__}); move it away to start the clock afresh"
                                ) from None
            if polygon is not None:
                self._area_polygon_m = self._checked_polygon(polygon)
            self._ui = dict(ui) if isinstance(ui, dict) else {}
            self._restore_history(history)
            self._next_id = max([self._next_id, int(info.get("next_mark_id", 0))])

    def _restore_history(self, history):
        """Take the undo/redo steps saved by the last sitting, if they fit the marks on disk."""
        if not history:
            return
        try:
            undo = [_step_from_json(step) for step in history["undo"]]
            redo = [_step_from_json(step) for step in history["redo"]]
            digest = str(history["marks_digest"])
        except (KeyError, TypeError, ValueError):
            self.history_note = "the saved undo history was unreadable and is dropped"
            return
        if digest != _marks_digest(self._marks.values()):
            # The counts file changed after the history was written (a kill between the
            # two writes, or an edit by hand): undoing would apply to other marks.
            self.history_note = "the saved undo history did not match the marks and is dropped"
            return
        self._undo, self._redo = undo, redo

    # ------------------------------------------------------------------ queries
    @property
    def marks(self) -> list[Mark]:
        """The current marks, in mark_id order."""
        return [self._marks[k] for k in sorted(self._marks)]

    def mark(self, mark_id) -> Mark:
        """The mark with `mark_id`; :class:`UserError` if there is none."""
        try:
            return self._marks[int(mark_id)]
        except (KeyError, TypeError, ValueError):
            raise UserError(f"mark_id: no mark {mark_id!r} in this session") from None

    def __len__(self):
        return len(self._marks)

    def __contains__(self, mark_id):
        return mark_id in self._marks

    @property
    def can_undo(self) -> bool:
        """Whether there is a change to undo."""
        return bool(self._undo)

    @property
    def can_redo(self) -> bool:
        """Whether there is an undone change to redo."""
        return bool(self._redo)

    @property
    def time_spent_s(self) -> float:
        """Active counting time over all sessions so far [s]."""
        return self._time_before_s + self._time_now_s

    @property
    def ui_state(self) -> dict:
        """The counter's view and settings as last saved (a copy; see :meth:`set_ui_state`)."""
        return json.loads(json.dumps(self._ui))

    @property
    def area_polygon_m(self):
        """The counting area's vertices ``((x_m, y_m), ...)``, or ``None`` for the whole surface."""
        return self._area_polygon_m

    @property
    def area_m2(self) -> float:
        """The counting area [m^2]: the polygon's, else the whole surface's."""
        if self._area_polygon_m is None:
            return self.surface.area_m2
        return polygon_area_m2(self._area_polygon_m)

    def in_area(self, marks=None):
        """The marks (default: all) whose centre lies in the counting area, in mark_id order.

        Craters are counted by their centre, as in craterstats and CraterTools: a crater
        whose centre is inside the area counts fully, one whose centre is outside not at all.
        """
        marks = self.marks if marks is None else list(marks)
        if self._area_polygon_m is None or not marks:
            return marks
        inside = points_in_polygon([m.x_m for m in marks], [m.y_m for m in marks],
                                   self._area_polygon_m)
        return [m for m, keep in zip(marks, inside) if keep]

    def is_below_smallest(self, diameter_m) -> bool:
        """Whether a diameter [m] is below the smallest countable size of the surface."""
        return float(diameter_m) < self.min_countable_diameter_m

    @property
    def min_countable_diameter_m(self) -> float:
        """Smallest countable diameter of the surface [m] (:func:`min_countable_diameter_m`)."""
        return min_countable_diameter_m(self.surface)

    def distance_m(self, x1_m, y1_m, x2_m, y2_m) -> float:
        """Distance between two positions [m]; minimum-image on a periodic surface
        (:meth:`ctem.io.SurfaceMeta.distance_m`)."""
        return float(self.surface.distance_m(x1_m, y1_m, x2_m, y2_m))

    def find_mark(self, x_m, y_m, *, tolerance_m=0.0):
        """The mark under a position, or ``None``.

        A mark is under the position when the position lies within its circle widened by
        `tolerance_m`; of several, the smallest (so a small crater inside a big one can
        be picked), and of equal sizes the nearest.
        """
        if not self._marks:
            return None
        marks = list(self._marks.values())
        xyd = np.array([(m.x_m, m.y_m, m.diameter_m) for m in marks])
        dist_m = self.surface.distance_m(float(x_m), float(y_m), xyd[:, 0], xyd[:, 1])
        under = np.flatnonzero(dist_m <= xyd[:, 2] / 2.0 + float(tolerance_m))
        if not under.size:
            return None
        # Smallest first, then nearest, then the lowest id (the order of the old loop).
        ids = np.array([marks[i].mark_id for i in under])
        best = np.lexsort((ids, dist_m[under], xyd[under, 2]))[0]
        return int(ids[best])

    def neighbour(self, mark_id, step):
        """The mark `step` places after `mark_id` in mark_id order, wrapping; ``None`` if no marks.

        With `mark_id` ``None`` (nothing selected) step +1 gives the first mark and -1 the last.
        """
        ids = sorted(self._marks)
        if not ids:
            return None
        if mark_id not in self._marks:
            return ids[0] if step > 0 else ids[-1]
        return ids[(ids.index(mark_id) + int(step)) % len(ids)]

    def to_table(self):
        """The marks as a counts table (pandas DataFrame, interfaces.md columns + ``crater_class``)."""
        import pandas as pd

        marks = self.marks
        columns = list(COUNTS_COLUMNS) + list(_OPTIONAL_COLUMNS)
        table = pd.DataFrame({
            "mark_id": np.array([m.mark_id for m in marks], dtype=np.int64),
            "surface_id": [self.surface.surface_id] * len(marks),
            "x_m": np.array([m.x_m for m in marks], dtype=np.float64),
            "y_m": np.array([m.y_m for m in marks], dtype=np.float64),
            "diameter_m": np.array([m.diameter_m for m in marks], dtype=np.float64),
            "counter": [self.counter] * len(marks),
            "created_utc": [m.created_utc for m in marks],
            "confidence": np.array([np.nan if m.confidence is None else m.confidence
                                    for m in marks], dtype=np.float64),
            "modified_utc": [m.modified_utc for m in marks],
            CLASS_COLUMN: [m.crater_class or "" for m in marks],
        }, columns=columns)
        return table

    # ------------------------------------------------------------------ changes
    def add(self, x_m, y_m, diameter_m, *, confidence=None, crater_class=None) -> Mark:
        """Record a new mark, save, and return it.

        Raises
        ------
        UserError
            Non-finite position, a diameter that is not > 0 or not smaller than the
            surface, a confidence outside [0, 1], a class not in :data:`CRATER_CLASSES`,
            or (non-periodic surface) a centre outside the image.
        """
        x_m, y_m = self._checked_position(x_m, y_m)
        now = utc_now_iso()
        mark = Mark(mark_id=self._next_id, x_m=x_m, y_m=y_m,
                    diameter_m=self._checked_diameter(diameter_m),
                    confidence=_checked_confidence(confidence),
                    crater_class=_checked_class(crater_class),
                    created_utc=now, modified_utc=now)
        self._next_id += 1
        self._apply(None, mark)
        return mark

    def move(self, mark_id, x_m, y_m) -> Mark:
        """Move a mark's centre to ``(x_m, y_m)`` [m], save, and return the new mark."""
        x_m, y_m = self._checked_position(x_m, y_m)
        return self._change(mark_id, x_m=x_m, y_m=y_m)

    def resize(self, mark_id, diameter_m) -> Mark:
        """Set a mark's diameter [m], save, and return the new mark."""
        return self._change(mark_id, diameter_m=self._checked_diameter(diameter_m))

    def set_confidence(self, mark_id, confidence) -> Mark:
        """Set (or, with ``None``, clear) a mark's confidence, save, and return the new mark."""
        return self._change(mark_id, confidence=_checked_confidence(confidence))

    def set_class(self, mark_id, crater_class) -> Mark:
        """Set (or, with ``None``, clear) a mark's class, save, and return the new mark."""
        return self._change(mark_id, crater_class=_checked_class(crater_class))

    def delete(self, mark_id) -> Mark:
        """Delete a mark, save, and return the deleted mark."""
        old = self.mark(mark_id)
        self._apply(old, None)
        return old

    def undo(self):
        """Revert the most recent change and save; return the affected mark id, or ``None``."""
        if not self._undo:
            return None
        before, after = self._undo.pop()
        self._set(before, after, before)
        self._redo.append((before, after))
        self._save()
        return (before or after).mark_id

    def redo(self):
        """Re-apply the most recently undone change and save; return its mark id, or ``None``."""
        if not self._redo:
            return None
        before, after = self._redo.pop()
        self._set(before, after, after)
        self._undo.append((before, after))
        self._save()
        return (before or after).mark_id

    def set_area_polygon(self, vertices_m) -> float:
        """Set the counting area to the polygon `vertices_m` ``[(x_m, y_m), ...]`` (or, with
        ``None``, the whole surface), save, and return the area [m^2].

        Raises
        ------
        UserError
            Fewer than 3 vertices, a non-finite vertex, a vertex off the surface, or a
            polygon of no area.
        """
        self._area_polygon_m = None if vertices_m is None else self._checked_polygon(vertices_m)
        self._save()
        return self.area_m2

    def set_ui_state(self, state, *, save=True) -> None:
        """Keep the counter's view and settings (a JSON-able dict) for the next sitting.

        The session stores `state` as given, without reading it (the widget owns its
        keys). It goes to disk with every save; ``save=True`` writes the sidecar now.
        """
        try:
            self._ui = json.loads(json.dumps(state))
        except (TypeError, ValueError):
            raise UserError("ui state: must be a JSON-able dict") from None
        if save:
            self._save_sidecar()

    def touch(self) -> None:
        """Note activity that changes no mark (e.g. panning) for the time spent; saves nothing."""
        self._tick()

    def close(self) -> None:
        """Add the time since the last action, save the sidecar (waiting for it) and release
        the lock (idempotent)."""
        self._tick()
        try:
            if self._lock is None or self._lock.held:
                self._save_sidecar()
            self.flush()
        finally:
            self._stop_writer()
            self.release_lock()

    def flush(self) -> None:
        """Wait until the sidecar written in the background is on disk; raise its write's
        error (a :class:`UserError`, e.g. disk full), if any. Nothing to wait for otherwise."""
        if self._sidecar_writer is not None:
            self._sidecar_writer.flush()

    def _stop_writer(self):
        if self._sidecar_writer is not None:
            self._sidecar_writer.stop()

    def release_lock(self) -> None:
        """Give the counter's lock back (idempotent); the session should not be changed after."""
        if self._lock is not None:
            self._lock.release()

    # ------------------------------------------------------------------ internals
    def _change(self, mark_id, **fields) -> Mark:
        old = self.mark(mark_id)
        new = replace(old, modified_utc=utc_now_iso(), **fields)
        self._apply(old, new)
        return new

    def _apply(self, before, after):
        self._set(before, after, after)
        self._undo.append((before, after))
        self._redo.clear()
        self._save()

    def _set(self, before, after, state):
        mark_id = (before or after).mark_id
        if state is None:
            self._marks.pop(mark_id, None)
        else:
            self._marks[mark_id] = state

    def _tick(self):
        now = self._clock()
        self._time_now_s += min(max(now - self._last_action, 0.0), self._idle_limit_s)
        self._last_action = now

    def _save(self):
        self._tick()
        # Counts first: they are what matters; the sidecar only carries bookkeeping.
        ctem_io.atomic_write_text(self.counts_path, self._counts_text())
        self._save_sidecar()

    def _counts_text(self) -> str:
        """The counts CSV as :func:`ctem.io.write_counts` writes :meth:`to_table` (same
        columns, order and ``%.6f`` floats; tested equal), from one cached line per mark:
        with thousands of marks, formatting only the changed one keeps a save in
        milliseconds (pandas takes ~80 ms for 3000 rows)."""
        return "\n".join([_COUNTS_HEADER] + [c[1] for c in self._cached_lines()]) + "\n"

    def _cached_lines(self):
        """``(mark, counts line, digest line)`` of every mark in mark_id order; a line is
        formatted once per mark version (a :class:`Mark` is frozen: a change is a new object)."""
        cache = self._line_cache
        out = []
        for mark_id in sorted(self._marks):
            mark = self._marks[mark_id]
            cached = cache.get(mark_id)
            if cached is None or cached[0] is not mark:
                cached = (mark, self._counts_line(mark), _digest_line(mark))
                cache[mark_id] = cached
            out.append(cached)
        if len(cache) > len(out):
            for gone in set(cache) - set(self._marks):
                del cache[gone]
        return out

    def _steps_json(self, steps):
        """The JSON of undo/redo steps, each serialised once (steps are never changed)."""
        cache = self._step_cache
        texts = []
        for step in steps:
            cached = cache.get(id(step))
            if cached is None or cached[0] is not step:
                cached = (step, json.dumps(_step_to_json(step), separators=(",", ":")))
                cache[id(step)] = cached
            texts.append(cached[1])
        return "[" + ",".join(texts) + "]"

    def _counts_line(self, m) -> str:
        conf = "" if m.confidence is None else f"{m.confidence:.6f}"
        fields = [str(m.mark_id), self.surface.surface_id, f"{m.x_m:.6f}", f"{m.y_m:.6f}",
                  f"{m.diameter_m:.6f}", self.counter, m.created_utc, conf, m.modified_utc,
                  m.crater_class or ""]
        return ",".join(_csv_field(f) for f in fields)

    def _save_sidecar(self):
        keep = SAVED_HISTORY_STEPS
        info = {
            "format": SESSION_FORMAT,
            "counter": self.counter,
            "surface_id": self.surface.surface_id,
            "time_spent_s": round(self.time_spent_s, 3),
            "num_marks": len(self._marks),
            "next_mark_id": self._next_id,
            "started_utc": self._started_utc,
            "last_saved_utc": utc_now_iso(),
            "num_openings": self._num_openings,
            "area_polygon_m": None if self._area_polygon_m is None
            else [list(v) for v in self._area_polygon_m],
            "ui": self._ui,
        }
        undo, redo = self._undo[-keep:], self._redo[-keep:]
        if len(self._step_cache) > 2 * (len(undo) + len(redo)) + 16:
            live = {id(step) for step in undo + redo}
            self._step_cache = {k: v for k, v in self._step_cache.items() if k in live}
        digest = hashlib.sha256("\n".join(c[2] for c in self._cached_lines()).encode()).hexdigest()
        # The same JSON as json.dumps(info | {"history": {...}}), from the cached steps.
        text = (json.dumps(info, separators=(",", ":"))[:-1]
                + f',"history":{{"marks_digest":"{digest}","undo":{self._steps_json(undo)},'
                  f'"redo":{self._steps_json(redo)}}}}}\n')
        if self._sidecar_writer is not None:
            self._sidecar_writer.submit(text)
        else:
            ctem_io.atomic_write_text(self.session_path, text)

    def _checked_position(self, x_m, y_m):
        x_m, y_m = float(x_m), float(y_m)
        if not (math.isfinite(x_m) and math.isfinite(y_m)):
            raise UserError(f"mark position: x_m and y_m must be finite (got {x_m!r}, {y_m!r})")
        s = self.surface
        width_m, height_m = s.side_m
        if s.periodic:
            x_m %= width_m
            y_m %= height_m
        else:
            half_m = s.pixel_size_m / 2.0
            if not (-half_m <= x_m < width_m - half_m and -half_m <= y_m < height_m - half_m):
                raise UserError(
                    f"mark position: must lie on the image, x_m in [{-half_m}, {width_m - half_m}),"
                    f" y_m in [{-half_m}, {height_m - half_m}) (got {x_m:.6g}, {y_m:.6g})")
        return x_m, y_m

    def _checked_diameter(self, diameter_m):
        diameter_m = float(diameter_m)
        largest_m = min(self.surface.side_m)
        if not (math.isfinite(diameter_m) and 0.0 < diameter_m <= largest_m):
            raise UserError(f"diameter_m: must be > 0 and <= {largest_m:g} m, the surface's "
                            f"side (got {diameter_m!r})")
        return diameter_m

    def _checked_polygon(self, vertices_m):
        try:
            pts = tuple((float(x), float(y)) for x, y in vertices_m)
        except (TypeError, ValueError):
            raise UserError("area_polygon_m: must be a list of (x_m, y_m) vertices") from None
        if len(pts) < 3:
            raise UserError(f"area_polygon_m: needs at least 3 vertices (got {len(pts)})")
        s = self.surface
        width_m, height_m = s.side_m
        half_m = s.pixel_size_m / 2.0
        for x, y in pts:
            if not (math.isfinite(x) and math.isfinite(y)
                    and -half_m <= x <= width_m - half_m and -half_m <= y <= height_m - half_m):
                raise UserError(f"area_polygon_m: every vertex must lie on the surface, x_m in "
                                f"[{-half_m:g}, {width_m - half_m:g}], y_m in "
                                f"[{-half_m:g}, {height_m - half_m:g}] (got {x:.6g}, {y:.6g})")
        if not polygon_area_m2(pts) > 0.0:
            raise UserError("area_polygon_m: the polygon encloses no area")
        return pts


def _checked_confidence(confidence):
    if confidence is None:
        return None
    confidence = float(confidence)
    if not 0.0 <= confidence <= 1.0:
        raise UserError(f"confidence: must be in [0, 1] or empty (got {confidence!r})")
    return confidence


def _checked_class(crater_class):
    if crater_class is None or crater_class == "":
        return None
    if crater_class not in CRATER_CLASSES:
        raise UserError(f"crater_class: must be one of {', '.join(CRATER_CLASSES)} or empty "
                        f"(got {crater_class!r})")
    return str(crater_class)


_COUNTS_HEADER = ",".join(list(COUNTS_COLUMNS) + list(_OPTIONAL_COLUMNS))


def _csv_field(text) -> str:
    """One CSV field, quoted as pandas (and the csv module) quote it: only when needed."""
    if any(c in text for c in ',"\n\r'):
        return '"' + text.replace('"', '""') + '"'
    return text


def _digest_line(m) -> str:
    """One mark as the digest reads it: as the counts file stores it (floats to 6 decimals)."""
    return (f"{m.mark_id},{m.x_m:.6f},{m.y_m:.6f},{m.diameter_m:.6f},"
            f"{'' if m.confidence is None else f'{m.confidence:.6f}'},{m.crater_class or ''}")


def _marks_digest(marks) -> str:
    """SHA-256 of the marks as the counts file stores them (floats to 6 decimals), by id."""
    text = "\n".join(_digest_line(m) for m in sorted(marks, key=lambda m: m.mark_id))
    return hashlib.sha256(text.encode()).hexdigest()


class LatestTextWriter:
    """Writes text to one file on a background thread, atomically, the latest text first.

    :meth:`submit` returns at once; the thread writes the most recent text submitted
    (texts submitted while a write runs replace each other: only the newest is written
    next), each write through :func:`ctem.io.atomic_write_text`, so the file always holds
    a whole earlier or later version. :meth:`flush` waits until the newest text is on disk.
    An error of a write (e.g. a :class:`UserError` for a full disk) is raised by the next
    :meth:`submit` or :meth:`flush`, so it is never lost silently.
    """

    def __init__(self, path):
        self.path = Path(path)
        self._cond = threading.Condition()
        self._pending = None
        self._busy = False
        self._error = None
        self._stopping = False
        self._thread = None

    def submit(self, text: str) -> None:
        """Queue `text` as the next content of the file (replacing a queued one)."""
        with self._cond:
            self._raise_error()
            self._pending = text
            if self._thread is None or not self._thread.is_alive():
                self._stopping = False
                self._thread = threading.Thread(target=self._run, name=f"write {self.path.name}",
                                                daemon=True)
                self._thread.start()
            self._cond.notify_all()

    def flush(self) -> None:
        """Wait until every submitted text is written; raise a write's error, if any."""
        with self._cond:
            while self._pending is not None or self._busy:
                self._cond.wait()
            self._raise_error()

    def stop(self) -> None:
        """Write what is queued, then end the thread (a later :meth:`submit` starts one)."""
        with self._cond:
            self._stopping = True
            self._cond.notify_all()
        if self._thread is not None:
            self._thread.join()

    def _raise_error(self):
        if self._error is not None:
            error, self._error = self._error, None
            raise error

    def _run(self):
        while True:
            with self._cond:
                while self._pending is None and not self._stopping:
                    self._cond.wait()
                if self._pending is None:
                    return
                text, self._pending = self._pending, None
                self._busy = True
            error = None
            try:
                ctem_io.atomic_write_text(self.path, text)
            except BaseException as exc:      # handed to the caller by submit/flush
                error = exc
            with self._cond:
                self._busy = False
                if error is not None:
                    self._error = error
                self._cond.notify_all()


def _step_to_json(step):
    return [None if m is None else asdict(m) for m in step]


def _step_from_json(step):
    before, after = (None if m is None else Mark(**m) for m in step)
    if before is None and after is None:
        raise ValueError("empty step")
    return before, after


def _isnan(value) -> bool:
    try:
        return math.isnan(float(value))
    except (TypeError, ValueError):
        return False


__all__ = [
    "SESSION_FORMAT", "CRATER_CLASSES", "CLASS_COLUMN", "SAVED_HISTORY_STEPS", "DEFAULT_SMALLEST_COUNTED_PX", "DEFAULT_IDLE_LIMIT_S", "Mark",
    "CountingSession", "min_countable_diameter_m", "validate_counter_name", "counts_path", "session_path", "utc_now_iso",
]
