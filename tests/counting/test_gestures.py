"""The gesture logic (counting.gestures) without a viewer: rim clicks, drag, edit, keys, area."""

import math

import numpy as np
import pytest

from counting.gestures import MIN_SCREEN_PX_SMALLEST, Gestures, preview_size_text, zoom_warning
from counting.session import CountingSession
from ctem.io import SurfaceMeta
from ctem import io as ctem_io
from ctem.errors import UserError

#: A sandbox-like surface: 1.25 mm pixels, 400 px (0.5 m) across.
SURFACE = SurfaceMeta(surface_id="g-1", pixel_size_m=1.25e-3, shape=(400, 400), periodic=True)


@pytest.fixture
def gestures(tmp_path):
    session = CountingSession.open(SURFACE, "gus", tmp_path)
    yield Gestures(session, grab_tolerance_m=2.5e-3)
    session.close()


def on_disk(g):
    return ctem_io.read_counts(g.session.counts_path)


def test_three_rim_clicks_with_a_live_preview_after_two(gestures):
    g = gestures
    cx, cy, r = 0.20, 0.15, 0.03
    pts = [(cx + r * math.cos(a), cy + r * math.sin(a)) for a in (0.3, 2.0, 4.4)]
    g.press(*pts[0])
    g.hover(0.1, 0.1)
    assert g.preview is None                               # one click: no circle yet
    g.press(*pts[1])
    g.hover(*pts[2])                                       # the cursor on the rim: the circle
    assert g.preview == pytest.approx((cx, cy, 2 * r), abs=1e-12)
    assert preview_size_text(g.preview) == "D = 60.0 mm"
    change = g.press(*pts[2])
    assert change.action == "add" and g.selected_id == change.mark.mark_id
    row = on_disk(g).iloc[0]
    assert (row.x_m, row.y_m, row.diameter_m) == pytest.approx((cx, cy, 2 * r), abs=1e-6)
    assert g.preview is None and g.rim_points_m == []


def test_drag_edit_move_and_resize(gestures):
    g = gestures
    g.set_tool("drag")
    g.press(0.10, 0.20)
    g.drag(0.13, 0.24)
    assert g.preview == pytest.approx((0.10, 0.20, 0.10))
    assert g.release(0.13, 0.24).mark.diameter_m == pytest.approx(0.10)
    g.press(0.3, 0.3)
    assert g.release(0.3, 0.3) .action is None             # a click is not a crater
    g.set_tool("edit")
    assert g.press(0.11, 0.19).action == "select"          # inside: move
    g.drag(0.16, 0.24)
    assert g.preview == pytest.approx((0.15, 0.25, 0.10))
    moved = g.release(0.16, 0.24)
    assert moved.action == "move" and (moved.mark.x_m, moved.mark.y_m) == pytest.approx((0.15, 0.25))
    g.press(0.15 + 0.05, 0.25)                              # on the rim: resize
    resized = g.release(0.15 + 0.07, 0.25)
    assert resized.action == "resize" and resized.mark.diameter_m == pytest.approx(0.14)
    g.press(0.45, 0.45)                                     # empty ground deselects
    assert g.selected_id is None
    assert len(on_disk(g)) == 1


def test_keyboard_flow_next_nudge_grow_class_confidence_delete(gestures):
    g = gestures
    g.set_tool("drag")
    for x in (0.1, 0.2, 0.3):
        g.press(x, 0.1)
        g.release(x + 0.02, 0.1)
    g.select(None)
    assert g.step_selection(+1).mark.mark_id == 1
    assert g.step_selection(-1).mark.mark_id == 3           # wraps
    before = g.session.mark(3)
    g.nudge(+2, -1)                                         # pixels of the DEM
    after = g.session.mark(3)
    assert (after.x_m - before.x_m, after.y_m - before.y_m) == pytest.approx((2.5e-3, -1.25e-3))
    g.grow(1.1)
    assert g.session.mark(3).diameter_m == pytest.approx(0.044)
    g.set_class("degraded")
    g.set_confidence(0.6)
    row = on_disk(g).set_index("mark_id").loc[3]
    assert row.crater_class == "degraded" and row.confidence == pytest.approx(0.6)
    g.set_tool("rim")                                       # new marks take the settings
    for a in (0.0, 2.0, 4.0):
        g.press(0.25 + 0.02 * math.cos(a), 0.3 + 0.02 * math.sin(a))
    new = g.session.mark(4)
    assert (new.crater_class, new.confidence) == ("degraded", pytest.approx(0.6))
    assert g.delete_selected().mark.mark_id == 4
    assert g.selected_id is None and len(on_disk(g)) == 3
    g.session.undo()                                        # every keyboard edit is one undo step
    assert 4 in g.session


def test_counting_area_by_clicks(gestures):
    g = gestures
    g.set_tool("area")
    for x, y in [(0.0, 0.0), (0.2, 0.0), (0.2, 0.1)]:
        g.press(x, y)
        g.release(x, y)
    g.press(-1.0, 0.3)                                      # clamped onto the surface
    assert g.area_vertices_m[-1] == pytest.approx((-0.625e-3, 0.3))
    g.cancel()
    with pytest.raises(UserError, match="click at least 3 vertices"):
        g.close_area()
    for x, y in [(0.0, 0.0), (0.2, 0.0), (0.2, 0.1)]:
        g.press(x, y)
    assert g.close_area().action == "area"
    assert g.session.area_m2 == pytest.approx(0.01)
    assert g.area_vertices_m == []


def test_zoom_warning_below_eight_screen_pixels():
    # Smallest countable 12.5 mm; 500 screen px per metre puts it on 6.25 px.
    assert "covers only 6.2 screen px" in zoom_warning(0.0125, 500.0)
    assert "12.5 mm" in zoom_warning(0.0125, 500.0)
    assert zoom_warning(0.0125, MIN_SCREEN_PX_SMALLEST / 0.0125) == ""
    assert np.isclose(MIN_SCREEN_PX_SMALLEST, 8.0)


def test_unknown_tool_and_bad_factor(gestures):
    with pytest.raises(UserError, match="tool: must be one of rim, drag, edit, area, pan"):
        gestures.set_tool("lasso")
    gestures.set_tool("drag")
    gestures.press(0.1, 0.1)
    gestures.release(0.15, 0.1)
    with pytest.raises(UserError, match="factor: must be > 0"):
        gestures.grow(0.0)
