"""Counting sessions (counting.session): every change on disk at once, undo/redo, resume."""

import json
import math

import numpy as np
import pytest

from counting.session import (
    DEFAULT_IDLE_LIMIT_S,
    CountingSession,
    counts_path,
    min_countable_diameter_m,
    validate_counter_name,
)
from ctem import io as ctem_io
from ctem.io import SurfaceMeta
from ctem.catalog import COUNTS_COLUMNS
from ctem.errors import UserError

SURFACE = SurfaceMeta(surface_id="pkg-0007", pixel_size_m=10.0, shape=(64, 64), periodic=True)
SIDE_M = 640.0


class FakeClock:
    """A monotonic clock the test advances by hand [s]."""

    def __init__(self):
        self.t = 1000.0

    def __call__(self):
        return self.t


def on_disk(session):
    """The marks in the session's counts file, as {mark_id: (x_m, y_m, diameter_m, conf)}."""
    table = ctem_io.read_counts(session.counts_path)
    out = {}
    for row in table.itertuples(index=False):
        conf = None if math.isnan(row.confidence) else row.confidence
        out[int(row.mark_id)] = (row.x_m, row.y_m, row.diameter_m, conf)
    return out


def in_memory(session):
    return {m.mark_id: (m.x_m, m.y_m, m.diameter_m, m.confidence) for m in session.marks}


def assert_saved(session):
    disk = on_disk(session)
    mem = in_memory(session)
    assert disk.keys() == mem.keys()
    for k in mem:
        # ctem.io writes floats with 6 decimals.
        np.testing.assert_allclose(np.array(disk[k][:3]), np.array(mem[k][:3]), atol=1e-6)
        assert (disk[k][3] is None) == (mem[k][3] is None)


def test_new_session_writes_an_empty_counts_file_at_once(tmp_path):
    s = CountingSession.open(SURFACE, "alice", tmp_path)
    assert s.counts_path == tmp_path / "counts-alice.csv"
    table = ctem_io.read_counts(s.counts_path)
    assert len(table) == 0
    assert list(table.columns[: len(COUNTS_COLUMNS)]) == list(COUNTS_COLUMNS)
    info = json.loads(s.session_path.read_text())
    assert info["counter"] == "alice" and info["surface_id"] == "pkg-0007"


def test_add_move_resize_confidence_delete_each_saved(tmp_path):
    s = CountingSession.open(SURFACE, "alice", tmp_path)
    a = s.add(100.0, 200.0, 150.0)
    assert_saved(s)
    b = s.add(300.0, 50.0, 80.0, confidence=0.5)
    assert (a.mark_id, b.mark_id) == (1, 2)
    assert_saved(s)
    s.move(a.mark_id, 110.0, 210.0)
    assert on_disk(s)[1][:2] == pytest.approx((110.0, 210.0))
    s.resize(a.mark_id, 175.0)
    assert on_disk(s)[1][2] == pytest.approx(175.0)
    s.set_confidence(a.mark_id, 0.9)
    assert on_disk(s)[1][3] == pytest.approx(0.9)
    s.delete(b.mark_id)
    assert set(on_disk(s)) == {1}
    table = ctem_io.read_counts(s.counts_path)
    assert table["surface_id"].tolist() == ["pkg-0007"]
    assert table["counter"].tolist() == ["alice"]
    assert table["modified_utc"].iloc[0] >= table["created_utc"].iloc[0]
    assert table["created_utc"].iloc[0].endswith("Z")


def test_undo_redo_walks_the_history_and_saves_each_step(tmp_path):
    s = CountingSession.open(SURFACE, "bob", tmp_path)
    s.add(10.0, 10.0, 100.0)
    s.add(20.0, 20.0, 120.0)
    s.move(1, 30.0, 40.0)
    s.resize(2, 90.0)
    s.delete(1)
    states = [in_memory(s)]
    for _ in range(5):
        assert s.can_undo
        s.undo()
        assert_saved(s)
        states.append(in_memory(s))
    assert not s.can_undo and s.undo() is None
    assert states[-1] == {}
    assert states[1][1][:2] == (30.0, 40.0)            # delete undone: mark 1 is back, moved
    assert states[3][1][:2] == (10.0, 10.0)            # move undone
    for expected in reversed(states[:-1]):
        s.redo()
        assert_saved(s)
        assert in_memory(s) == expected
    assert not s.can_redo and s.redo() is None


def test_a_new_change_clears_the_redo_stack_and_ids_are_not_reused(tmp_path):
    s = CountingSession.open(SURFACE, "bob", tmp_path)
    s.add(10.0, 10.0, 100.0)
    s.undo()
    assert s.can_redo
    c = s.add(50.0, 50.0, 100.0)
    assert not s.can_redo
    assert c.mark_id == 2


def test_positions_wrap_on_a_periodic_surface(tmp_path):
    s = CountingSession.open(SURFACE, "carol", tmp_path)
    m = s.add(-5.0, SIDE_M + 15.0, 100.0)
    assert (m.x_m, m.y_m) == pytest.approx((SIDE_M - 5.0, 15.0))
    # Minimum-image distance across the edge.
    assert s.distance_m(1.0, 1.0, SIDE_M - 1.0, 1.0) == pytest.approx(2.0)     # x first
    assert s.distance_m(1.0, 1.0, 1.0, SIDE_M - 1.0) == pytest.approx(2.0)
    assert s.distance_m(0.0, 0.0, 30.0, 40.0) == pytest.approx(50.0)
    assert s.find_mark(10.0, 20.0) == m.mark_id              # across the x edge
    assert s.find_mark(10.0, 60.0) == m.mark_id
    assert s.find_mark(60.0, 10.0) is None                   # (x, y) order: not (y, x)
    assert s.find_mark(320.0, 320.0) is None


def test_find_mark_prefers_the_small_crater_inside_a_big_one(tmp_path):
    s = CountingSession.open(SURFACE, "carol", tmp_path)
    big = s.add(300.0, 300.0, 400.0)
    small = s.add(360.0, 300.0, 40.0)
    assert s.find_mark(362.0, 300.0) == small.mark_id
    assert s.find_mark(250.0, 300.0) == big.mark_id
    assert s.find_mark(385.0, 300.0, tolerance_m=10.0) == small.mark_id


def test_smallest_countable_size_from_surface_or_ten_pixels():
    assert min_countable_diameter_m(SURFACE) == 100.0
    s2 = SurfaceMeta(surface_id="x", pixel_size_m=2.0, shape=(8, 8), smallest_counted_diameter_m=33.0)
    assert min_countable_diameter_m(s2) == 33.0


def test_below_smallest_flag(tmp_path):
    s = CountingSession.open(SURFACE, "dave", tmp_path)
    assert s.is_below_smallest(99.9) and not s.is_below_smallest(100.0)


@pytest.mark.parametrize("args, match", [
    ((float("nan"), 1.0, 10.0), "x_m and y_m must be finite"),
    ((1.0, 1.0, 0.0), "diameter_m: must be > 0"),
    ((1.0, 1.0, -3.0), "diameter_m: must be > 0"),
    ((1.0, 1.0, 1000.0), "diameter_m: must be > 0 and <= 640"),
])
def test_bad_marks_are_refused_and_nothing_is_written(tmp_path, args, match):
    s = CountingSession.open(SURFACE, "erin", tmp_path)
    before = s.counts_path.read_bytes()
    with pytest.raises(UserError, match=match):
        s.add(*args)
    assert s.counts_path.read_bytes() == before
    assert not s.can_undo


def test_bad_confidence_and_unknown_mark(tmp_path):
    s = CountingSession.open(SURFACE, "erin", tmp_path)
    with pytest.raises(UserError, match=r"confidence: must be in \[0, 1\]"):
        s.add(1.0, 1.0, 100.0, confidence=1.5)
    with pytest.raises(UserError, match="mark_id: no mark 7"):
        s.move(7, 1.0, 1.0)


def test_non_periodic_surface_refuses_marks_off_the_image(tmp_path):
    surface = SurfaceMeta(surface_id="dem", pixel_size_m=1.0, shape=(10, 10), periodic=False)
    s = CountingSession.open(surface, "erin", tmp_path)
    s.add(9.4, 0.0, 2.0)
    with pytest.raises(UserError, match="must lie on the image"):
        s.add(9.6, 0.0, 2.0)


@pytest.mark.parametrize("name", ["", "a b", "../x", "-lead", "x" * 65, None, "ä"])
def test_counter_names_are_validated(name):
    with pytest.raises(UserError, match="counter: a name is required"):
        validate_counter_name(name)


def test_resume_continues_marks_ids_and_time(tmp_path):
    clock = FakeClock()
    s = CountingSession.open(SURFACE, "frank", tmp_path, clock=clock)
    s.add(100.0, 100.0, 120.0, confidence=0.25)
    clock.t += 30.0
    s.add(200.0, 200.0, 130.0)
    clock.t += 10.0
    s.close()
    assert s.time_spent_s == pytest.approx(40.0)
    marks_before = in_memory(s)

    clock2 = FakeClock()
    r = CountingSession.open(SURFACE, "frank", tmp_path, clock=clock2)
    assert in_memory(r).keys() == marks_before.keys()
    for k, v in marks_before.items():
        assert in_memory(r)[k] == pytest.approx(v)
    assert r.marks[0].confidence == pytest.approx(0.25) and r.marks[1].confidence is None
    assert r.can_undo                                      # the history of the earlier sitting is kept
    clock2.t += 5.0
    m = r.add(300.0, 300.0, 140.0)
    assert m.mark_id == 3
    assert r.time_spent_s == pytest.approx(45.0)
    info = json.loads(r.session_path.read_text())
    assert info["time_spent_s"] == pytest.approx(45.0) and info["num_openings"] == 2
    assert info["num_marks"] == 3


def test_idle_gaps_are_capped_in_the_time_spent(tmp_path):
    clock = FakeClock()
    s = CountingSession.open(SURFACE, "gina", tmp_path, clock=clock, idle_limit_s=60.0)
    clock.t += 3600.0                                      # an hour away from the desk
    s.add(1.0, 1.0, 100.0)
    clock.t += 20.0
    s.touch()
    clock.t += 5.0
    s.add(2.0, 2.0, 100.0)
    assert s.time_spent_s == pytest.approx(60.0 + 25.0)
    assert DEFAULT_IDLE_LIMIT_S == 300.0


def test_resume_refuses_another_surface_or_counter(tmp_path):
    s = CountingSession.open(SURFACE, "hank", tmp_path)
    s.add(1.0, 1.0, 100.0)
    s.close()
    other = SurfaceMeta(surface_id="pkg-9999", pixel_size_m=10.0, shape=(64, 64))
    with pytest.raises(UserError, match="belongs to surface_id pkg-0007, not pkg-9999"):
        CountingSession.open(other, "hank", tmp_path)
    # A file renamed by hand to another counter is refused too.
    (tmp_path / "counts-ivy.csv").write_bytes(s.counts_path.read_bytes())
    with pytest.raises(UserError, match="holds marks of counter hank, not ivy"):
        CountingSession.open(SURFACE, "ivy", tmp_path)


@pytest.mark.parametrize("text, match", [
    ("not,a,counts,file\n1,2,3,4\n", "lacks column"),
    ("mark_id,surface_id,x_m,y_m,diameter_m,counter,created_utc\n"
     "1,pkg-0007,abc,1,1,jo,2024\n", "column x_m must be a finite number"),
    ("mark_id,surface_id,x_m,y_m,diameter_m,counter,created_utc\n"
     "1,pkg-0007,1,1,-4,jo,2024\n", "column diameter_m must be > 0"),
    ("mark_id,surface_id,x_m,y_m,diameter_m,counter,created_utc,confidence\n"
     "1,pkg-0007,1,1,4,jo,2024,3\n", r"confidence must be (a number )?in \[0, 1\]"),
    ("", "is empty"),
])
def test_a_damaged_counts_file_is_refused_and_left_untouched(tmp_path, text, match):
    path = counts_path(tmp_path, "jo")
    path.write_text(text)
    with pytest.raises(UserError, match=match):
        CountingSession.open(SURFACE, "jo", tmp_path)
    assert path.read_text() == text


def test_a_damaged_session_sidecar_is_refused(tmp_path):
    s = CountingSession.open(SURFACE, "kim", tmp_path)
    s.close()
    s.session_path.write_text("{not json")
    with pytest.raises(UserError, match="not a valid session file"):
        CountingSession.open(SURFACE, "kim", tmp_path)


def test_same_gestures_same_file_contents_apart_from_times(tmp_path):
    """Two sessions fed the same gestures write the same marks (determinism)."""
    tables = []
    for name in ("lee", "max"):
        s = CountingSession.open(SURFACE, name, tmp_path)
        s.add(10.0, 20.0, 110.0)
        s.add(30.0, 40.0, 120.0, confidence=1.0)
        s.move(1, 15.0, 25.0)
        s.undo()
        s.redo()
        tables.append(ctem_io.read_counts(s.counts_path)[["mark_id", "x_m", "y_m", "diameter_m",
                                                           "confidence"]])
    assert tables[0].equals(tables[1])


# ---------------------------------------------------------------- classes, area, resume, lock
def test_classes_are_saved_in_an_extra_column_and_validated(tmp_path):
    s = CountingSession.open(SURFACE, "olga", tmp_path)
    a = s.add(100.0, 100.0, 120.0, crater_class="ghost")
    b = s.add(200.0, 200.0, 120.0)
    s.set_class(b.mark_id, "secondary")
    table = ctem_io.read_counts(s.counts_path)
    assert table["crater_class"].tolist() == ["ghost", "secondary"]
    s.set_class(a.mark_id, None)
    assert ctem_io.read_counts(s.counts_path)["crater_class"].fillna("").tolist() == ["", "secondary"]
    with pytest.raises(UserError, match="crater_class: must be one of fresh, degraded, ghost, secondary"):
        s.add(1.0, 1.0, 100.0, crater_class="big")
    s.undo()                                               # the class change is one undo step
    assert s.mark(a.mark_id).crater_class == "ghost"
    s.close()
    r = CountingSession.open(SURFACE, "olga", tmp_path)
    assert [m.crater_class for m in r.marks] == ["ghost", "secondary"]
    r.close()


def test_counting_area_polygon_gives_the_area_and_the_marks_inside(tmp_path):
    s = CountingSession.open(SURFACE, "pia", tmp_path)
    assert s.area_m2 == pytest.approx(SIDE_M**2)
    inside = s.add(150.0, 100.0, 120.0)
    s.add(500.0, 500.0, 120.0)
    # A right triangle with legs 400 m and 300 m: 60,000 m^2.
    assert s.set_area_polygon([(0.0, 0.0), (400.0, 0.0), (0.0, 300.0)]) == pytest.approx(6.0e4)
    assert [m.mark_id for m in s.in_area()] == [inside.mark_id]
    with pytest.raises(UserError, match="area_polygon_m: needs at least 3 vertices"):
        s.set_area_polygon([(0.0, 0.0), (1.0, 1.0)])
    with pytest.raises(UserError, match="every vertex must lie on the surface"):
        s.set_area_polygon([(0.0, 0.0), (900.0, 0.0), (0.0, 10.0)])
    with pytest.raises(UserError, match="encloses no area"):
        s.set_area_polygon([(0.0, 0.0), (10.0, 10.0), (20.0, 20.0)])
    s.close()
    r = CountingSession.open(SURFACE, "pia", tmp_path)
    assert r.area_polygon_m == ((0.0, 0.0), (400.0, 0.0), (0.0, 300.0))
    assert r.area_m2 == pytest.approx(6.0e4)
    r.set_area_polygon(None)
    assert r.area_m2 == pytest.approx(SIDE_M**2)
    r.close()


def test_undo_history_and_settings_survive_a_resume(tmp_path):
    s = CountingSession.open(SURFACE, "quin", tmp_path)
    s.add(100.0, 100.0, 120.0)
    s.add(200.0, 200.0, 130.0)
    s.move(1, 110.0, 120.0)
    s.undo()                                               # one step on the redo stack
    s.set_ui_state({"tool": "drag", "view": {"centre_m": [1.0, 2.0], "zoom": 3.5}})
    s.close()
    r = CountingSession.open(SURFACE, "quin", tmp_path)
    assert r.ui_state == {"tool": "drag", "view": {"centre_m": [1.0, 2.0], "zoom": 3.5}}
    assert r.can_redo and r.history_note == ""
    r.redo()
    assert r.mark(1).x_m == pytest.approx(110.0)
    r.undo()
    r.undo()                                               # undoes the add of mark 2
    r.undo()                                               # undoes the add of mark 1
    assert len(r) == 0 and not r.can_undo
    assert r.add(5.0, 5.0, 100.0).mark_id == 3             # ids are never reused, even after undo
    r.close()


def test_a_history_that_does_not_fit_the_marks_is_dropped(tmp_path):
    s = CountingSession.open(SURFACE, "rita", tmp_path)
    s.add(100.0, 100.0, 120.0)
    s.close()
    # The counts file changed behind the sidecar's back (an edit by hand).
    table = ctem_io.read_counts(s.counts_path)
    table.loc[0, "x_m"] = 300.0
    ctem_io.write_counts(s.counts_path, table)
    r = CountingSession.open(SURFACE, "rita", tmp_path)
    assert not r.can_undo and "did not match the marks" in r.history_note
    assert r.mark(1).x_m == pytest.approx(300.0)
    r.close()


def test_one_session_per_counter_and_folder(tmp_path):
    from counting.lock import lock_path, read_lock

    s = CountingSession.open(SURFACE, "sam", tmp_path)
    assert read_lock(lock_path(tmp_path, "sam"))["pid"] == __import__("os").getpid()
    with pytest.raises(UserError, match="counter: sam already has this package open in another window"):
        CountingSession.open(SURFACE, "sam", tmp_path)
    other = CountingSession.open(SURFACE, "tom", tmp_path)   # another counter: fine
    s.close()
    assert not lock_path(tmp_path, "sam").exists()
    again = CountingSession.open(SURFACE, "sam", tmp_path)   # closed: may open again
    again.close()
    other.close()


def test_a_stale_lock_is_cleared(tmp_path):
    import subprocess
    import sys

    from counting.lock import holder, lock_path

    # A lock left by a process that has exited.
    proc = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True, check=True)
    dead_pid = int(proc.stdout)
    path = lock_path(tmp_path, "ursula")
    path.write_text(json.dumps({"pid": dead_pid, "host": __import__("socket").gethostname()}))
    assert holder(path) is None
    s = CountingSession.open(SURFACE, "ursula", tmp_path)
    assert s._lock.cleared_stale
    s.close()
    # A half-written lock (not JSON) is stale too.
    path.write_text('{"pid": ')
    CountingSession.open(SURFACE, "ursula", tmp_path).close()


def test_next_and_previous_mark_wrap_in_id_order(tmp_path):
    s = CountingSession.open(SURFACE, "vera", tmp_path)
    assert s.neighbour(None, +1) is None
    for x in (10.0, 20.0, 30.0):
        s.add(x, x, 100.0)
    s.delete(2)
    assert [s.neighbour(None, +1), s.neighbour(None, -1)] == [1, 3]
    assert [s.neighbour(1, +1), s.neighbour(3, +1), s.neighbour(1, -1)] == [3, 1, 3]
    s.close()


def test_the_fast_counts_writer_equals_ctem_io_write_counts(tmp_path):
    """The session's cached-line CSV is byte for byte what ctem.io.write_counts writes."""
    surface = SurfaceMeta(surface_id='odd,"id"', pixel_size_m=10.0, shape=(64, 64))
    s = CountingSession.open(surface, "wes", tmp_path)
    s.add(1.0 / 3.0, 2.0, 100.0, confidence=0.25, crater_class="fresh")
    s.add(600.0, 0.0, 123.456789, crater_class="ghost")
    s.add(5.0, 5.0, 100.0)
    s.set_confidence(3, 1.0)
    s.delete(2)
    ctem_io.write_counts(tmp_path / "ref.csv", s.to_table())
    assert s.counts_path.read_bytes() == (tmp_path / "ref.csv").read_bytes()
    assert ctem_io.read_counts(s.counts_path)["surface_id"].tolist() == ['odd,"id"'] * 2
    s.close()


def test_the_sidecar_from_cached_steps_is_the_plain_json_of_the_history(tmp_path):
    """The sidecar assembled from cached step texts and cached digest lines holds what a
    json.dumps of the whole history gives, after every kind of change."""
    from counting.session import _marks_digest, _step_to_json

    s = CountingSession.open(SURFACE, "xena", tmp_path)
    for k in range(6):
        s.add(10.0 * k, 20.0, 100.0 + k, confidence=0.5 if k % 2 else None)
    s.move(2, 300.0, 310.0)
    s.set_class(3, "fresh")
    s.delete(4)
    s.undo()
    s.undo()
    s.redo()
    s.set_ui_state({"tool": "edit"})
    info = json.loads(s.session_path.read_text())
    assert info["history"] == {"marks_digest": _marks_digest(s.marks),
                               "undo": [_step_to_json(st) for st in s._undo],
                               "redo": [_step_to_json(st) for st in s._redo]}
    assert info["ui"] == {"tool": "edit"} and info["num_marks"] == 6
    s.close()
    r = CountingSession.open(SURFACE, "xena", tmp_path)      # the digest fits: history kept
    assert r.history_note == "" and r.can_undo and r.can_redo
    r.close()


def test_a_sidecar_written_in_the_background_is_complete_after_flush_and_close(tmp_path):
    s = CountingSession.open(SURFACE, "yves", tmp_path, sidecar_in_background=True)
    for k in range(40):
        s.add(5.0 * k, 7.0, 100.0)
        assert len(ctem_io.read_counts(s.counts_path)) == k + 1     # counts: before add returns
    s.flush()
    info = json.loads(s.session_path.read_text())
    assert info["num_marks"] == 40 and info["next_mark_id"] == 41
    s.delete(40)
    s.close()                                                       # waits for the last write
    assert json.loads(s.session_path.read_text())["num_marks"] == 39
    r = CountingSession.open(SURFACE, "yves", tmp_path)
    assert r.history_note == "" and r.can_undo and len(r) == 39
    r.undo()
    assert len(r) == 40
    r.close()


def test_a_failed_background_write_is_raised_not_lost(tmp_path, monkeypatch):
    import counting.session as session_module

    s = CountingSession.open(SURFACE, "zoe", tmp_path, sidecar_in_background=True)
    s.flush()
    real = session_module.ctem_io.atomic_write_text

    def failing(path, text):
        if path == s.session_path:
            raise UserError(f"disk full writing {path}")
        real(path, text)

    monkeypatch.setattr(session_module.ctem_io, "atomic_write_text", failing)
    s.add(100.0, 100.0, 100.0)                  # the counts file is written; the sidecar fails
    assert len(ctem_io.read_counts(s.counts_path)) == 1
    with pytest.raises(UserError, match="disk full writing .*counts-zoe.session.json"):
        s.flush()
    monkeypatch.setattr(session_module.ctem_io, "atomic_write_text", real)
    s.add(200.0, 200.0, 100.0)
    s.close()
    assert json.loads(s.session_path.read_text())["num_marks"] == 2


def test_a_session_takes_the_one_surface_meta_and_x_before_y(tmp_path):
    """The surface is ctem.io.SurfaceMeta (a surface.json dict is read into one); every
    position argument is x first: add(x, y, d), find_mark(x, y), distance_m(x1, y1, x2, y2)."""
    import inspect

    s = CountingSession.open(SURFACE.to_dict(), "ada", tmp_path)
    assert isinstance(s.surface, SurfaceMeta) and s.surface == SURFACE
    # A non-square, non-periodic surface tells x (columns, 30 px) from y (rows, 20 px).
    flat = SurfaceMeta(surface_id="rect", pixel_size_m=1.0, shape=(20, 30), periodic=False)
    r = CountingSession.open(flat, "bea", tmp_path)
    m = r.add(25.0, 5.0, 4.0)                       # x = 25 m is on the image, y = 25 m would not be
    assert (m.x_m, m.y_m) == (25.0, 5.0)
    with pytest.raises(UserError, match="y_m in"):
        r.add(5.0, 25.0, 4.0)
    assert r.find_mark(25.5, 5.0) == m.mark_id and r.find_mark(5.0, 25.0) is None
    assert r.distance_m(0.0, 0.0, 3.0, 4.0) == pytest.approx(5.0)
    assert s.distance_m(10.0, 0.0, 630.0, 0.0) == pytest.approx(20.0)     # minimum image in x
    for name in ("add", "move", "find_mark", "distance_m"):
        params = list(inspect.signature(getattr(CountingSession, name)).parameters)
        xs = [p for p in params if p.startswith("x")]
        ys = [p for p in params if p.startswith("y")]
        assert xs and all(params.index(x) < params.index(y) for x, y in zip(xs, ys)), name
    s.close()
    r.close()
