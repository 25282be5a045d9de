"""The napari dock widget, driven through the marks layer's mouse callbacks (needs Xvfb)."""

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("napari")

from napari.utils.interactions import (  # noqa: E402
    mouse_move_callbacks,
    mouse_press_callbacks,
    mouse_release_callbacks,
)

from napari.utils._proxies import ReadOnlyWrapper  # noqa: E402

from counting._reader import ELEVATION_LAYER, HILLSHADE_LAYER, get_reader  # noqa: E402
from counting._sample_data import SAMPLE_CRATERS_PX, make_sample_package  # noqa: E402
from counting._widget import GUIDE_LAYER, MARKS_LAYER, open_in_viewer  # noqa: E402
from counting.hillshade import hillshade  # noqa: E402
from ctem import io as ctem_io  # noqa: E402
from ctem.errors import UserError  # noqa: E402

pytestmark = pytest.mark.gui
PIXEL_M = 10.0
#: The README's screenshot; regenerated only with CTEM_UPDATE_FIGURES=1 so that a test run
#: never modifies the working tree.
FIGURE = Path(__file__).resolve().parents[2] / "docs" / "figures" / "counting_session.png"


@dataclass
class _Event:
    """A synthetic napari mouse event (world position in metres, (y, x))."""

    type: str
    position: tuple = (0.0, 0.0)
    is_dragging: bool = False
    button: int = 1
    modifiers: list = field(default_factory=list)
    pos: np.ndarray = field(default_factory=lambda: np.zeros(2))
    view_direction: list | None = None
    up_direction: list | None = None
    dims_displayed: list = field(default_factory=lambda: [0, 1])
    handled: bool = False


def Event(*args, **kwargs):  # noqa: N802 - reads like the event class it wraps
    """Wrapped as napari wraps vispy events, so a drag generator sees the latest event."""
    return ReadOnlyWrapper(_Event(*args, **kwargs), exceptions=("handled",))


def click(layer, y_m, x_m):
    mouse_press_callbacks(layer, Event("mouse_press", (y_m, x_m)))
    mouse_release_callbacks(layer, Event("mouse_release", (y_m, x_m)))


def drag(layer, start, end, steps=4):
    mouse_press_callbacks(layer, Event("mouse_press", start))
    for t in np.linspace(0, 1, steps)[1:]:
        pos = tuple(np.asarray(start) + t * (np.asarray(end) - np.asarray(start)))
        mouse_move_callbacks(layer, Event("mouse_move", pos, is_dragging=True))
    mouse_release_callbacks(layer, Event("mouse_release", end))


def saved(widget):
    return ctem_io.read_counts(widget.session.counts_path)


def press_key(layer, key):
    """Call what `key` is bound to on the layer (as napari's key handler would)."""
    from napari.utils.key_bindings import coerce_keybinding

    return layer.keymap[coerce_keybinding(key)](layer)


@pytest.fixture
def package(tmp_path):
    return make_sample_package(tmp_path / "pkg")


@pytest.fixture
def counting(make_napari_viewer, package):
    viewer = make_napari_viewer()
    viewer, widget = open_in_viewer(package, counter="tester", viewer=viewer)
    yield viewer, widget
    widget.release()


def test_layers_are_in_metres_and_the_truth_is_absent(counting):
    viewer, widget = counting
    names = [layer.name for layer in viewer.layers]
    assert names[:2] == [HILLSHADE_LAYER, ELEVATION_LAYER] and MARKS_LAYER in names
    hs = viewer.layers[HILLSHADE_LAYER]
    np.testing.assert_allclose(hs.scale, (PIXEL_M, PIXEL_M))
    assert viewer.layers[ELEVATION_LAYER].visible is False
    assert viewer.canvas.overlays.scale_bar.visible
    assert [str(u) for u in hs.units] == ["meter", "meter"]
    assert widget.session.counts_path.exists() and len(saved(widget)) == 0


def test_three_clicks_on_the_rim_make_one_saved_mark(counting):
    viewer, widget = counting
    layer = viewer.layers[MARKS_LAYER]
    widget.set_tool("rim")
    cy, cx, r = 400.0, 420.0, 170.0
    for ang in (0.3, 2.0, 4.4):
        click(layer, cy + r * np.sin(ang), cx + r * np.cos(ang))
    table = saved(widget)
    assert len(table) == 1
    row = table.iloc[0]
    assert (row.x_m, row.y_m, row.diameter_m) == pytest.approx((cx, cy, 2 * r), abs=1e-5)
    assert row.counter == "tester" and row.surface_id == "sample-0001"
    np.testing.assert_allclose(layer.data, [[cy, cx]], atol=1e-9)
    np.testing.assert_allclose(layer.size, [2 * r], atol=1e-9)


def test_collinear_clicks_are_refused_with_a_message(counting):
    viewer, widget = counting
    layer = viewer.layers[MARKS_LAYER]
    widget.set_tool("rim")
    for x in (100.0, 200.0, 300.0):
        click(layer, 500.0, x)
    assert len(saved(widget)) == 0
    assert "lie on one line" in widget.status_label.value


def test_drag_from_centre_to_rim_and_the_guide_preview(counting):
    viewer, widget = counting
    layer = viewer.layers[MARKS_LAYER]
    widget.set_tool("drag")
    mouse_press_callbacks(layer, Event("mouse_press", (600.0, 300.0)))
    mouse_move_callbacks(layer, Event("mouse_move", (600.0, 390.0), is_dragging=True))
    guide = viewer.layers[GUIDE_LAYER]
    assert guide.size[-1] == pytest.approx(180.0)          # the preview circle follows the drag
    mouse_release_callbacks(layer, Event("mouse_release", (600.0, 420.0)))
    row = saved(widget).iloc[0]
    assert (row.x_m, row.y_m, row.diameter_m) == pytest.approx((300.0, 600.0, 240.0), abs=1e-6)


def test_a_small_crater_gets_a_warning_and_is_kept(counting):
    viewer, widget = counting
    layer = viewer.layers[MARKS_LAYER]
    widget.set_tool("drag")
    drag(layer, (200.0, 200.0), (200.0, 230.0))           # D = 60 m < 100 m (10 px)
    assert len(saved(widget)) == 1
    assert "D = 60.0 m is below the smallest countable size 100 m" in widget.status_label.value
    # The guide ring at the cursor has the smallest countable size.
    mouse_move_callbacks(layer, Event("mouse_move", (700.0, 700.0)))
    assert viewer.layers[GUIDE_LAYER].size[0] == pytest.approx(100.0)


def test_edit_moves_and_resizes_then_keys_delete_undo_redo(counting):
    viewer, widget = counting
    layer = viewer.layers[MARKS_LAYER]
    widget.set_tool("drag")
    drag(layer, (500.0, 500.0), (500.0, 600.0))            # D = 200 m at (500, 500)
    press_key(layer, "E")
    assert widget.tool == "edit" and layer.mouse_pan is False
    drag(layer, (510.0, 490.0), (560.0, 540.0))            # grab inside: move by (+50, +50)
    row = saved(widget).iloc[0]
    assert (row.x_m, row.y_m, row.diameter_m) == pytest.approx((550.0, 550.0, 200.0), abs=1e-6)
    drag(layer, (550.0, 650.0), (550.0, 700.0))            # grab the rim: resize to D = 300 m
    assert saved(widget).iloc[0].diameter_m == pytest.approx(300.0, abs=1e-6)
    assert widget.selected_id == 1
    press_key(layer, "Delete")
    assert len(saved(widget)) == 0
    press_key(layer, "Control-Z")
    assert saved(widget).iloc[0].diameter_m == pytest.approx(300.0, abs=1e-6)
    press_key(layer, "Control-Z")
    assert saved(widget).iloc[0].diameter_m == pytest.approx(200.0, abs=1e-6)
    press_key(viewer, "Control-Shift-Z")                   # bound on the viewer as well
    assert saved(widget).iloc[0].diameter_m == pytest.approx(300.0, abs=1e-6)
    # Holding Space pans instead of editing; releasing it gives the tool back.
    hold = press_key(layer, "Space")
    next(hold)
    assert layer.mouse_pan is True
    drag(layer, (550.0, 550.0), (900.0, 900.0))            # a pan: the mark stays put
    assert saved(widget).iloc[0].x_m == pytest.approx(550.0, abs=1e-6)
    with pytest.raises(StopIteration):
        next(hold)
    assert layer.mouse_pan is False
    # Clicking empty ground deselects.
    click(layer, 100.0, 100.0)
    assert widget.selected_id is None


def test_confidence_is_recorded_for_new_and_selected_marks(counting):
    viewer, widget = counting
    layer = viewer.layers[MARKS_LAYER]
    widget.confidence_check.value = True
    widget.confidence_spin.value = 0.5
    widget.set_tool("drag")
    drag(layer, (300.0, 800.0), (300.0, 900.0))
    assert saved(widget).iloc[0].confidence == pytest.approx(0.5)
    widget.set_tool("edit")
    click(layer, 300.0, 800.0)
    widget.confidence_spin.value = 0.75
    assert saved(widget).iloc[0].confidence == pytest.approx(0.75)


def test_shading_controls_recompute_the_hillshade_debounced(counting, package, qtbot):
    viewer, widget = counting
    before = viewer.layers[HILLSHADE_LAYER].data.copy()
    widget.azimuth_slider.value = 90.0
    widget.sun_elevation_slider.value = 20.0
    widget.exaggeration_spin.value = 3.0
    # Debounced: nothing is recomputed until the sliders rest.
    np.testing.assert_array_equal(viewer.layers[HILLSHADE_LAYER].data, before)
    qtbot.waitUntil(lambda: not widget._shading_timer.isActive(), timeout=5000)
    z = ctem_io.read_dem(package / "dem.tif")
    expected = hillshade(z, PIXEL_M, azimuth_deg=90.0, elevation_deg=20.0, vertical_exaggeration=3.0)
    np.testing.assert_allclose(viewer.layers[HILLSHADE_LAYER].data, expected, atol=3e-7)
    widget.contrast_spin.value = 5.0
    widget.update_shading()
    lo, hi = viewer.layers[HILLSHADE_LAYER].contrast_limits
    assert (lo, hi) == pytest.approx(tuple(np.percentile(expected, [5.0, 95.0])))
    widget.elevation_check.value = True
    assert viewer.layers[ELEVATION_LAYER].visible


def test_keys_are_released_when_the_widget_closes(counting):
    viewer, widget = counting
    from napari.utils.key_bindings import coerce_keybinding

    key = coerce_keybinding("Control-Z")
    layer = viewer.layers[MARKS_LAYER]
    assert key in viewer.keymap and key in layer.keymap
    widget.release()
    assert key not in viewer.keymap and key not in layer.keymap


def test_resume_shows_the_marks_of_the_earlier_session(make_napari_viewer, package):
    viewer, widget = open_in_viewer(package, counter="again", viewer=make_napari_viewer())
    widget.set_tool("drag")
    drag(viewer.layers[MARKS_LAYER], (300.0, 300.0), (300.0, 400.0))
    widget.release()
    viewer2, widget2 = open_in_viewer(package, counter="again", viewer=make_napari_viewer())
    np.testing.assert_allclose(viewer2.layers[MARKS_LAYER].data, [[300.0, 300.0]], atol=1e-6)
    assert "1 mark in counts-again.csv" in widget2.status_label.value
    widget2.release()


def test_no_session_without_a_counter_name(make_napari_viewer, package):
    viewer, widget = open_in_viewer(package, viewer=make_napari_viewer())
    widget.start_button.changed.emit(True)                 # pressing the button
    assert widget.session is None
    assert "counter: a name is required" in widget.status_label.value
    with pytest.raises(UserError, match="counter: a name is required"):
        widget.start_session()
    widget.release()


def test_the_reader_opens_packages_and_refuses_the_truth(make_napari_viewer, package, tmp_path):
    viewer = make_napari_viewer()
    layers = viewer.open(package, plugin="ctem-calibration")
    assert [layer.name for layer in layers] == [HILLSHADE_LAYER, ELEVATION_LAYER]
    from counting._widget import CountingWidget

    widget = CountingWidget(viewer)                          # adopts the package just read
    assert widget.package is not None and widget.package.surface.surface_id == "sample-0001"
    truth = package / "truth.csv"
    truth.write_text("crater_id,x_m,y_m,diameter_m\n1,2,3,4\n")
    reader = get_reader(str(truth))
    with pytest.raises(UserError, match="truth table; counting is blind"):
        reader(str(truth))
    with pytest.raises(UserError, match="engine run directory"):
        get_reader(str(package))(str(package))
    with pytest.raises(UserError, match="engine run directory"):
        widget.load_package(package)
    widget.release()


#: Size of the README's screenshot [px]: the whole window, docks and status bar included.
SCREENSHOT_SIZE = (1600, 1000)


def test_screenshot_of_a_session(make_napari_viewer, package, tmp_path, qtbot):
    """Renders the sample package with marks to a 1600 x 1000 PNG of the whole window
    (docs/figures/counting_session.png when CTEM_UPDATE_FIGURES=1; regenerate with
    ``CTEM_UPDATE_FIGURES=1 .venv/bin/python -m pytest tests/counting/test_widget.py
    -k screenshot -o xvfb_width=1920 -o xvfb_height=1200 -o xvfb_colordepth=24``). The
    dock fits that height, so the window keeps the size asked for."""
    import os

    figure = FIGURE if os.environ.get("CTEM_UPDATE_FIGURES") == "1" else tmp_path / "counting_session.png"
    viewer = make_napari_viewer()
    viewer.window.resize(*SCREENSHOT_SIZE)
    viewer, widget = open_in_viewer(package, counter="demo", viewer=viewer)
    viewer.window._qt_window.show()
    qtbot.wait(50)
    size = viewer.window._qt_window.size()
    assert (size.width(), size.height()) == SCREENSHOT_SIZE
    viewer.reset_view()
    layer = viewer.layers[MARKS_LAYER]
    widget.set_tool("area")
    for y, x in ((30.0, 30.0), (30.0, 1250.0), (1250.0, 1250.0), (1250.0, 30.0)):
        click(layer, y, x)
    press_key(layer, "Enter")
    widget.set_tool("rim")
    row, col, d_px = SAMPLE_CRATERS_PX[0]
    cy, cx, r = row * PIXEL_M, col * PIXEL_M, d_px * PIXEL_M / 2
    for ang in (0.2, 2.3, 4.2):
        click(layer, cy + r * np.sin(ang), cx + r * np.cos(ang))
    widget.set_tool("drag")
    for row, col, d_px in SAMPLE_CRATERS_PX[1:4]:
        drag(layer, (row * PIXEL_M, col * PIXEL_M), (row * PIXEL_M, (col + d_px / 2) * PIXEL_M))
    press_key(layer, "W")                                   # the newest mark: degraded
    widget.set_tool("edit")
    click(layer, SAMPLE_CRATERS_PX[1][0] * PIXEL_M, SAMPLE_CRATERS_PX[1][1] * PIXEL_M)
    press_key(layer, "F")
    widget.set_tool("rim")
    click(layer, 700.0, 1100.0)                             # a three-click mark in progress:
    click(layer, 900.0, 1000.0)                             # the preview circle follows the cursor
    mouse_move_callbacks(layer, Event("mouse_move", (800.0, 860.0)))
    assert len(saved(widget)) == 4
    widget.update_panel()
    figure.parent.mkdir(parents=True, exist_ok=True)
    qtbot.wait(50)
    img = viewer.screenshot(path=str(figure), canvas_only=False, flash=False)
    assert img.shape[:2] == SCREENSHOT_SIZE[::-1]
    assert img[..., :3].std() > 10                         # not a blank frame
    assert figure.stat().st_size > 20_000
    widget.release()


# ------------------------------------------------------------------ issue 17: real counters
def _canvas_size(viewer):
    return viewer.window._qt_viewer.canvas.native.size()


def test_the_canvas_never_moves_and_messages_stay_in_the_status_line(counting, qtbot):
    from napari.utils.notifications import notification_manager

    viewer, widget = counting
    viewer.window._qt_window.resize(1200, 800)
    viewer.window._qt_window.show()
    qtbot.wait(50)
    before = _canvas_size(viewer)
    dock_width = widget.native.width()
    records = len(notification_manager.records)
    long = "mark 12: " + "a long message that would have widened the dock " * 6 + "(undo with Ctrl-Z)"
    widget._report(long, warning=True)
    qtbot.wait(50)
    assert _canvas_size(viewer) == before and widget.native.width() == dock_width
    assert widget.status_label.value.endswith("(undo with Ctrl-Z)")     # wrapped, not cut
    assert widget.status_label.native.wordWrap()
    # A refused gesture reports in the status line, never as a pop-up over the canvas.
    layer = viewer.layers[MARKS_LAYER]
    for x in (100.0, 200.0, 300.0):
        click(layer, 500.0, x)
    assert "lie on one line" in widget.status_label.value
    assert len(notification_manager.records) == records
    assert _canvas_size(viewer) == before
    # Resizing the window keeps the same part of the surface in view (the zoom refits).
    zoom = viewer.camera.zoom
    widget._on_canvas_resized(type("E", (), {"size": (before.width() // 2, before.height() // 2)})())
    assert viewer.camera.zoom == pytest.approx(zoom / 2, rel=0.02)


def test_sizes_read_in_si_prefixes_on_a_millimetre_surface(make_napari_viewer, tmp_path):
    pkg = make_sample_package(tmp_path / "sandbox", pixel_size_m=1.25e-3)
    viewer, widget = open_in_viewer(pkg, counter="mm", viewer=make_napari_viewer())
    layer = viewer.layers[MARKS_LAYER]
    widget.set_tool("drag")
    mouse_press_callbacks(layer, Event("mouse_press", (0.05, 0.05)))
    mouse_move_callbacks(layer, Event("mouse_move", (0.05, 0.0625), is_dragging=True))
    assert "D = 25.0 mm" in widget.readout_label.value                   # live size readout
    mouse_release_callbacks(layer, Event("mouse_release", (0.05, 0.0625)))
    assert widget.status_label.value == "mark 1: D = 25.0 mm saved (1 marks)"
    drag(layer, (0.1, 0.1), (0.1, 0.105))                                # D = 10 mm < 12.5 mm
    assert "D = 10.0 mm is below the smallest countable size 12.5 mm" in widget.status_label.value
    mouse_move_callbacks(layer, Event("mouse_move", (0.0125, 0.1)))
    assert widget.readout_label.value.startswith("x 100 mm, y 12.5 mm; guide ring: 12.5 mm")
    assert "1.25 mm" in widget.package_label.value
    import re

    assert not re.search(r"(?<![\d.])0\.0 m", widget.status_label.value + widget.readout_label.value)
    widget.release()


def test_napari_point_tools_and_the_trash_lose_no_mark(counting, qtbot):
    viewer, widget = counting
    layer = viewer.layers[MARKS_LAYER]
    widget.set_tool("drag")
    drag(layer, (300.0, 300.0), (300.0, 350.0))
    # napari's add mode: key 2 is ours (confidence 0.4 of the selected mark), P is "previous".
    press_key(layer, "2")
    press_key(layer, "P")
    assert layer.mode == "pan_zoom" and saved(widget).confidence.tolist() == [pytest.approx(0.4)]
    on_disk = saved(widget)
    layer.mode = "add"                                      # the layer button, or code
    assert layer.mode == "pan_zoom"
    # A point put in by napari's own add route is not a mark: it is taken out again.
    layer.add(np.array([[700.0, 700.0]]))
    assert len(layer.data) == 1 and saved(widget).equals(on_disk)
    assert "napari's own point tools are off" in widget.status_label.value
    # napari's delete routes do not delete behind the session's back.
    layer.selected_data = {0}
    layer.remove_selected()
    assert len(layer.data) == 1 and len(saved(widget)) == 1
    # The layer list's trash button removes the selected (always the marks) layer: it comes
    # straight back, and marking and saving go on.
    viewer.layers.selection.active = layer
    viewer.layers.remove_selected()
    assert MARKS_LAYER in viewer.layers
    qtbot.waitUntil(lambda: viewer.layers.selection.active is layer, timeout=1000)
    assert "cannot be removed while you count" in widget.status_label.value
    drag(layer, (600.0, 600.0), (600.0, 660.0))
    assert len(saved(widget)) == 2 and len(layer.data) == 2
    # Another layer cannot take the mouse away from the marks.
    viewer.layers.selection.active = viewer.layers[HILLSHADE_LAYER]
    qtbot.waitUntil(lambda: viewer.layers.selection.active is layer, timeout=1000)
    assert _qt_selected_layer_names(viewer) == [MARKS_LAYER]
    # Only what means something to a counter in napari's layer controls.
    controls = viewer.window._qt_viewer.controls.widgets[layer]
    for name in ("_symbol_combobox_control", "_current_size_slider_control", "_face_color_control"):
        assert not any(w.isVisibleTo(controls) for row in getattr(controls, name).get_widget_controls()
                       for w in row)
    assert not controls.addition_button.isVisibleTo(controls)
    assert not controls.delete_button.isVisibleTo(controls)


def test_a_second_window_for_the_same_counter_is_refused(make_napari_viewer, package):
    viewer, widget = open_in_viewer(package, counter="twin", viewer=make_napari_viewer())
    with pytest.raises(UserError, match="counter: twin already has this package open"):
        open_in_viewer(package, counter="twin", viewer=make_napari_viewer())
    _, other = open_in_viewer(package, counter="sister", viewer=make_napari_viewer())
    assert other.session.counter == "sister"                             # others may count
    other.release()
    widget.release()


def test_resume_restores_view_lighting_tool_confidence_class_area_and_undo(make_napari_viewer, package):
    viewer, widget = open_in_viewer(package, counter="back", viewer=make_napari_viewer())
    layer = viewer.layers[MARKS_LAYER]
    widget.azimuth_slider.value = 120.0
    widget.sun_elevation_slider.value = 25.0
    widget.exaggeration_spin.value = 2.5
    widget.set_confidence(0.8)
    widget.set_class("ghost")
    widget.set_tool("area")
    for y, x in ((0.0, 0.0), (0.0, 800.0), (600.0, 800.0)):
        click(layer, y, x)
    press_key(layer, "Enter")
    assert widget.session.area_m2 == pytest.approx(0.5 * 800.0 * 600.0)
    widget.set_tool("drag")
    drag(layer, (100.0, 500.0), (100.0, 560.0))
    viewer.camera.center = (400.0, 300.0)
    viewer.camera.zoom = 2.5
    widget.release()
    viewer2, widget2 = open_in_viewer(package, counter="back", viewer=make_napari_viewer())
    assert tuple(viewer2.camera.center)[-2:] == pytest.approx((400.0, 300.0))
    assert viewer2.camera.zoom == pytest.approx(2.5)
    assert (widget2.azimuth_slider.value, widget2.sun_elevation_slider.value,
            widget2.exaggeration_spin.value) == (120.0, 25.0, 2.5)
    assert widget2.tool == "drag" and widget2.tool_combo.value == "drag"
    assert widget2.confidence_check.value and widget2.confidence_spin.value == pytest.approx(0.8)
    assert widget2.class_combo.value == "ghost"
    assert widget2.session.area_m2 == pytest.approx(2.4e5)
    assert len(viewer2.layers["counting area"].data) == 1
    drag(viewer2.layers[MARKS_LAYER], (200.0, 200.0), (200.0, 260.0))
    row = saved(widget2).iloc[-1]
    assert (row.confidence, row.crater_class) == (pytest.approx(0.8), "ghost")
    press_key(viewer2.layers[MARKS_LAYER], "Control-Z")
    press_key(viewer2.layers[MARKS_LAYER], "Control-Z")                  # into the last sitting
    assert len(saved(widget2)) == 0
    widget2.release()


def test_counter_keys_rings_table_panel_and_exports(counting, tmp_path, qtbot):
    from counting._widget import MIN_RING_PX, RING_WIDTH_PX

    viewer, widget = counting
    layer = viewer.layers[MARKS_LAYER]
    widget.set_tool("drag")
    for y, x, r in ((200.0, 200.0, 80.0), (600.0, 900.0, 40.0), (1000.0, 400.0, 120.0)):
        drag(layer, (y, x), (y, x + r))
    # Class and confidence keys act on the newest (selected) mark.
    press_key(layer, "3")
    press_key(layer, "G")
    row = saved(widget).set_index("mark_id").loc[3]
    assert (row.confidence, row.crater_class) == (pytest.approx(0.6), "ghost")
    # Keyboard flow: next/previous (centring the view), nudge, grow.
    press_key(layer, "N")
    assert widget.selected_id == 1
    assert tuple(viewer.camera.center)[-2:] == pytest.approx((200.0, 200.0))
    press_key(layer, "P")
    assert widget.selected_id == 3
    press_key(layer, "Right")
    press_key(layer, "Shift-Up")
    m = widget.session.mark(3)
    assert (m.x_m, m.y_m) == pytest.approx((400.0 + PIXEL_M, 1000.0 - 10 * PIXEL_M))
    press_key(layer, "=")
    assert widget.session.mark(3).diameter_m == pytest.approx(240.0 * 1.05)
    # Ring widths are constant on screen at any zoom; small marks are still drawn.
    for zoom in (0.2, 4.0):
        viewer.camera.zoom = zoom
        assert np.allclose(layer.border_width, RING_WIDTH_PX / zoom)
    assert layer.canvas_size_limits[0] == MIN_RING_PX
    assert "zoom in: the smallest countable crater (100 m) covers only 20.0" not in widget.readout_label.value
    viewer.camera.zoom = 0.05                                            # 100 m on 5 screen px
    assert "zoom in: the smallest countable crater (100 m) covers only 5.0 screen px" in \
        widget.readout_label.value
    # Mark ids drawn beside the rings; count in the panel.
    assert list(layer.features["mark_id"]) == [1, 2, 3] and layer.text.visible
    assert widget.count_label.value.startswith("3 marks; 3 in the whole surface of 1.64 km²")
    # The table (refilled when the counter pauses) sorts by size; a click centres the view.
    qtbot.waitUntil(lambda: widget.panel.num_drawn == 3, timeout=5000)
    widget.table.view.sortByColumn(1, __import__("qtpy").QtCore.Qt.SortOrder.AscendingOrder)
    assert [widget.table.mark_id_at(i) for i in range(3)] == [2, 1, 3]
    widget.table.click_row(0)
    assert widget.selected_id == 2
    assert tuple(viewer.camera.center)[-2:] == pytest.approx((600.0, 900.0))
    # The live SFD / R-plot panel follows (debounced).
    qtbot.waitUntil(lambda: widget.panel.num_drawn == 3, timeout=5000)
    # Exports: .scc with the counting area.
    out = widget.export(tmp_path / "t.scc")
    assert "Total_area = 1.6384 <km^2>" in out.read_text()


# ------------------------------------------------------------------ issue 17: what was left
def _layer_matches_session(layer, widget):
    """The marks layer shows exactly the session's marks: positions, sizes, ids, texts, colours."""
    from counting._widget import MARK_COLOUR, SELECTED_COLOUR, SMALL_MARK_COLOUR

    marks = widget.session.marks
    np.testing.assert_allclose(layer.data, [(m.y_m, m.x_m) for m in marks] or np.empty((0, 2)))
    np.testing.assert_allclose(layer.size, [m.diameter_m for m in marks])
    assert list(layer.features["mark_id"]) == [m.mark_id for m in marks]
    assert [str(t) for t in layer.text.values] == [str(m.mark_id) for m in marks]
    smallest = widget.session.min_countable_diameter_m
    expected = [SELECTED_COLOUR if m.mark_id == widget.selected_id else
                SMALL_MARK_COLOUR if m.diameter_m < smallest else MARK_COLOUR for m in marks]
    np.testing.assert_allclose(layer.border_color, np.array(expected).reshape(-1, 4), atol=1e-6)


def test_incremental_layer_writes_keep_the_layer_equal_to_the_session(counting, qtbot):
    """Adds append one row, moves and selections rewrite only what changed; every path
    (add, move, resize, delete in the middle, undo, redo, napari's own edit) ends equal."""
    viewer, widget = counting
    layer = viewer.layers[MARKS_LAYER]
    widget.set_tool("drag")
    for k, (y, x, r) in enumerate(((200.0, 200.0, 80.0), (600.0, 900.0, 30.0),
                                   (1000.0, 400.0, 120.0), (300.0, 1000.0, 60.0))):
        drag(layer, (y, x), (y, x + r))
        _layer_matches_session(layer, widget)
    widget.select(2)                                           # a middle mark: then delete it
    widget.delete_selected()
    _layer_matches_session(layer, widget)
    assert list(layer.features["mark_id"]) == [1, 3, 4]
    widget.undo()                                              # back in the middle
    _layer_matches_session(layer, widget)
    widget.set_tool("edit")
    drag(layer, (1000.0, 400.0), (1050.0, 450.0))              # move mark 3
    _layer_matches_session(layer, widget)
    widget.redo()                                              # nothing to redo after a move
    widget.undo()
    _layer_matches_session(layer, widget)
    # Ring widths follow the zoom for marks made after a zoom too.
    viewer.camera.zoom = 3.0
    widget.set_tool("drag")
    drag(layer, (700.0, 700.0), (700.0, 740.0))
    from counting._widget import RING_WIDTH_PX

    assert np.allclose(layer.border_width, RING_WIDTH_PX / 3.0)
    _layer_matches_session(layer, widget)
    # The table follows by inserts and removals, in id order, once the counter pauses.
    qtbot.waitUntil(lambda: widget.table.model.rowCount() == 5, timeout=5000)
    assert [m.mark_id for m in widget.table.model.marks] == [1, 2, 3, 4, 5]
    widget.session.delete(1)
    widget.update_panel()
    assert [m.mark_id for m in widget.table.model.marks] == [2, 3, 4, 5]
    assert widget.table.model.rows[0][0][0] == "2"
    # The panel's curves hold the marks and its axes span them.
    d = sorted(m.diameter_m for m in widget.session.marks)
    x, n = widget.panel.sfd_line.get_data()
    assert sorted(x) == pytest.approx(d) and max(n) == pytest.approx(4 / widget.session.area_m2)
    lo, hi = widget.panel.ax_sfd.get_xlim()
    assert lo <= d[0] and hi >= d[-1]
    # A change of selection redraws no curve; a change of size does.
    draws = []
    widget.panel.canvas.draw_idle = lambda: draws.append(1)
    widget.select(3)
    widget.update_panel()
    assert draws == []
    widget.session.resize(3, 55.0)
    widget.update_panel()
    assert draws == [1]


def _blue_pixels(img, rows, cols):
    """How many pixels of the screenshot block look like the area's blue edge."""
    block = img[rows, cols, :3].astype(int)
    return int(((block[..., 2] - block[..., 0]) > 60).sum())


def test_the_counting_area_draws_every_edge_at_constant_screen_width(counting, qtbot):
    """The polygon's vertices reach the Shapes layer as (y, x), and all four edges of a
    rectangle are drawn RING_WIDTH_PX wide on screen at the zoom it was drawn at (the
    polygon used to get napari's default 1 m edge, a fraction of a screen pixel on a
    zoomed-out view, and only some edges showed)."""
    from counting._widget import AREA_LAYER, RING_WIDTH_PX

    viewer, widget = counting
    viewer.window._qt_window.resize(1600, 1000)
    viewer.window._qt_window.show()
    qtbot.wait(20)
    size = viewer.window._qt_viewer.canvas.native.size()
    cy, cx = 500.0, 625.0
    z = min(0.4, 0.8 * min(size.width() / 950.0, size.height() / 800.0))   # all in view
    viewer.camera.center = (cy, cx)
    viewer.camera.zoom = z
    layer = viewer.layers[MARKS_LAYER]
    widget.set_tool("area")
    corners_yx = ((100.0, 150.0), (100.0, 1100.0), (900.0, 1100.0), (900.0, 150.0))
    for y, x in corners_yx:
        click(layer, y, x)
    press_key(layer, "Enter")
    area = viewer.layers[AREA_LAYER]
    assert widget.session.area_polygon_m == tuple((x, y) for y, x in corners_yx)
    np.testing.assert_allclose(area.data[0], corners_yx)
    assert area.shape_type == ["polygon"]
    assert area.edge_width[0] * z == pytest.approx(RING_WIDTH_PX)
    qtbot.wait(50)
    img = viewer.screenshot(canvas_only=True, flash=False)
    h, w = img.shape[:2]
    assert (h, w) == (size.height(), size.width())

    def screen(y, x):
        return int(round(h / 2 + (y - cy) * z)), int(round(w / 2 + (x - cx) * z))

    (top, left), (bottom, right) = screen(100.0, 150.0), screen(900.0, 1100.0)
    mid_r, mid_c = (top + bottom) // 2, (left + right) // 2
    for name, rows, cols in (("top", slice(top - 3, top + 4), slice(mid_c - 20, mid_c + 20)),
                             ("bottom", slice(bottom - 3, bottom + 4), slice(mid_c - 20, mid_c + 20)),
                             ("left", slice(mid_r - 20, mid_r + 20), slice(left - 3, left + 4)),
                             ("right", slice(mid_r - 20, mid_r + 20), slice(right - 3, right + 4))):
        assert _blue_pixels(img, rows, cols) >= 40, name       # 40 px along, >= 1 px across


def _qt_selected_layer_names(viewer):
    view = viewer.window._qt_viewer.layers
    return sorted(index.data() for index in view.selectionModel().selectedRows())


def test_only_the_marks_layer_is_selected_after_setup_and_resume(make_napari_viewer, package, qtbot):
    """napari highlights the selected layers in its list: the marks layer alone, never
    the guide or the counting area, in the model and in the Qt list, after a start, a
    resume, the trash button and a click on another layer."""
    viewer, widget = open_in_viewer(package, counter="sel", viewer=make_napari_viewer())
    qtbot.wait(20)
    for _ in range(2):
        assert [lay.name for lay in viewer.layers.selection] == [MARKS_LAYER]
        assert viewer.layers.selection.active is viewer.layers[MARKS_LAYER]
        assert _qt_selected_layer_names(viewer) == [MARKS_LAYER]
        layer = viewer.layers[MARKS_LAYER]
        widget.set_tool("drag")
        drag(layer, (300.0, 300.0), (300.0, 350.0))
        viewer.layers.selection.active = viewer.layers[GUIDE_LAYER]   # a click in the list
        qtbot.wait(20)
        assert _qt_selected_layer_names(viewer) == [MARKS_LAYER]
        viewer.layers.remove_selected()                                 # the trash button
        qtbot.wait(20)
        assert _qt_selected_layer_names(viewer) == [MARKS_LAYER]
        widget.release()
        viewer, widget = open_in_viewer(package, counter="sel", viewer=make_napari_viewer())
        qtbot.wait(20)
    assert len(widget.session) == 2
    widget.release()


def test_napari_points_help_never_reaches_the_status_bar(counting, qtbot):
    """The status bar's help shows the plugin's keys, not napari's point tools, after a
    start, a tool change and napari's own mode switch."""
    from counting._widget import HELP_TEXT

    viewer, widget = counting
    status_bar = viewer.window._qt_window.statusBar()
    layer = viewer.layers[MARKS_LAYER]

    def shown():
        return viewer.help, status_bar._help.text() if hasattr(status_bar, "_help") else viewer.help

    assert shown() == (HELP_TEXT, HELP_TEXT)
    for action in (lambda: widget.set_tool("edit"), lambda: setattr(layer, "mode", "add"),
                   lambda: setattr(layer, "mode", "select"), lambda: widget.set_tool("pan"),
                   viewer.update_status_from_cursor):
        action()
        qtbot.wait(5)
        assert shown() == (HELP_TEXT, HELP_TEXT)
        assert "for add points" not in layer.help and "transform" not in viewer.help
