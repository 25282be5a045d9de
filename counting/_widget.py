"""napari dock widget: turns viewer events into :class:`counting.session.CountingSession` calls.

A thin adapter. Every decision about marks (validation, wrapping, undo, saving) is made
by the session; file formats by :mod:`counting.io`; the shading by
:mod:`counting.hillshade`. This module owns only layers, controls, mouse gestures and
key bindings. World coordinates are metres ``(y_m, x_m)``: image layers are scaled by
the pixel size and the marks layer has unit scale.

Tools (and their keys, bound in code on the viewer and on the marks layer, released
when the widget closes): ``R`` three clicks on the rim, ``D`` drag from centre to
rim, ``E`` edit (drag a mark's inside to move it, its rim to resize it), ``Z``
pan/zoom, ``Space`` (held) pans with any tool. ``Escape`` cancels the gesture and the selection, ``Delete``/``Backspace``
deletes the selected mark, ``Control-Z`` undoes and ``Control-Shift-Z`` redoes.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from magicgui.widgets import (
    CheckBox,
    ComboBox,
    Container,
    FloatSlider,
    FloatSpinBox,
    Label,
    LineEdit,
    PushButton,
)
from napari.viewer import Viewer

from counting._reader import (
    ELEVATION_LAYER,
    HILLSHADE_LAYER,
    METADATA_KEY,
    package_layer_data,
)
from counting.geometry import circle_from_centre_and_rim, circle_through_three_points
from counting.hillshade import hillshade
from counting.io import export_counts, export_diam, load_package
from counting.session import CountingSession
from ctem.errors import UserError

MARKS_LAYER = "crater marks"
GUIDE_LAYER = "guide"

#: Tools: value -> label shown in the tool menu.
TOOLS = {
    "rim": "three clicks on the rim (R)",
    "drag": "drag centre to rim (D)",
    "edit": "select, move, resize (E)",
    "pan": "pan / zoom (Z)",
}

#: Colours of the marks [RGBA].
MARK_COLOUR = (1.0, 0.85, 0.0, 1.0)
SMALL_MARK_COLOUR = (1.0, 0.45, 0.0, 1.0)
SELECTED_COLOUR = (0.0, 1.0, 1.0, 1.0)
GUIDE_COLOUR = (0.4, 1.0, 0.4, 0.8)

#: The rim of a mark, for the edit tool, is within this fraction of its radius.
RIM_GRAB_FRACTION = 0.2


class CountingWidget(Container):
    """Counting controls for one viewer: one package, one session at a time.

    Parameters
    ----------
    viewer : napari.viewer.Viewer
        The viewer to count in.
    """

    def __init__(self, viewer: Viewer):
        super().__init__(labels=True)
        self._viewer = viewer
        self.package = None
        self.session = None
        self.marks_layer = None
        self.guide_layer = None
        self.tool = "rim"
        self.selected_id = None
        self._rim_points_m: list[tuple[float, float]] = []
        self._preview = None          # (y_m, x_m, diameter_m) of the circle being drawn
        self._cursor_m = None
        self._bound_keys: list[tuple[object, str, object]] = []

        self.package_label = Label(label="Package", value="(none: open a package or DEM)")
        self.counter_edit = LineEdit(label="Counter")
        self.start_button = PushButton(text="Start / resume session")
        self.tool_combo = ComboBox(label="Tool", choices=[(v, k) for k, v in TOOLS.items()],
                                   value="rim")
        self.confidence_check = CheckBox(text="Record confidence", value=False)
        self.confidence_spin = FloatSpinBox(label="Confidence", min=0.0, max=1.0, step=0.25,
                                            value=1.0)
        self.undo_button = PushButton(text="Undo (Ctrl-Z)")
        self.redo_button = PushButton(text="Redo (Ctrl-Shift-Z)")
        self.delete_button = PushButton(text="Delete selected (Del)")
        self.azimuth_slider = FloatSlider(label="Sun azimuth [deg]", min=0.0, max=360.0,
                                          value=315.0)
        self.sun_elevation_slider = FloatSlider(label="Sun elevation [deg]", min=1.0, max=90.0,
                                                value=45.0)
        self.exaggeration_spin = FloatSpinBox(label="Vertical exaggeration", min=0.0, max=100.0,
                                              step=0.5, value=1.0)
        self.contrast_spin = FloatSpinBox(label="Contrast clip [%]", min=0.0, max=20.0, step=0.5,
                                          value=0.5)
        self.elevation_check = CheckBox(text="Show raw elevation", value=False)
        self.export_csv_button = PushButton(text="Export counts CSV…")
        self.export_diam_button = PushButton(text="Export craterstats .diam…")
        self.status_label = Label(label="Status", value="")

        self.extend([
            self.package_label, self.counter_edit, self.start_button, self.tool_combo,
            self.confidence_check, self.confidence_spin, self.undo_button, self.redo_button,
            self.delete_button, self.azimuth_slider, self.sun_elevation_slider,
            self.exaggeration_spin, self.contrast_spin, self.elevation_check,
            self.export_csv_button, self.export_diam_button, self.status_label,
        ])
        self.start_button.changed.connect(lambda: self._guard(self.start_session))
        self.tool_combo.changed.connect(lambda value: self.set_tool(value))
        self.undo_button.changed.connect(lambda: self._guard(self.undo))
        self.redo_button.changed.connect(lambda: self._guard(self.redo))
        self.delete_button.changed.connect(lambda: self._guard(self.delete_selected))
        self.confidence_spin.changed.connect(lambda: self._guard(self._on_confidence_changed))
        for w in (self.azimuth_slider, self.sun_elevation_slider, self.exaggeration_spin,
                  self.contrast_spin):
            w.changed.connect(lambda: self._guard(self.update_shading))
        self.elevation_check.changed.connect(lambda: self._on_elevation_toggled())
        self.export_csv_button.changed.connect(lambda: self._guard(self._on_export_csv))
        self.export_diam_button.changed.connect(lambda: self._guard(self._on_export_diam))
        viewer.layers.events.inserted.connect(self._on_layer_inserted)
        self.native.destroyed.connect(self._on_destroyed)
        self._adopt_from_layers()

    # ------------------------------------------------------------ small helpers
    def _input_state(self) -> dict:
        """The controls' values as a plain dict."""
        return {
            "counter": self.counter_edit.value.strip(),
            "tool": self.tool_combo.value,
            "confidence": self.confidence_spin.value if self.confidence_check.value else None,
            "azimuth_deg": self.azimuth_slider.value,
            "elevation_deg": self.sun_elevation_slider.value,
            "vertical_exaggeration": self.exaggeration_spin.value,
            "contrast_clip_percent": self.contrast_spin.value,
        }

    def _guard(self, func, *args):
        """Run a handler; show a UserError in the status line and napari's notifications."""
        try:
            return func(*args)
        except UserError as exc:
            self._report(str(exc), warning=True)
            return None

    def _report(self, message, *, warning=False):
        self.status_label.value = message
        self._viewer.status = message
        if warning:
            from napari.utils.notifications import show_warning

            show_warning(message)

    @property
    def _pixel_size_m(self):
        return self.package.surface.pixel_size_m

    # ------------------------------------------------------------ package
    def load_package(self, path, *, pixel_size_m=None):
        """Open a package or DEM (refusing truth, see :func:`counting.io.load_package`)."""
        package = load_package(path, pixel_size_m=pixel_size_m)
        for name in (HILLSHADE_LAYER, ELEVATION_LAYER):
            if name in self._viewer.layers:
                self._viewer.layers.remove(name)
        state = self._input_state()
        self.package = package
        for data, kwargs, _kind in package_layer_data(
                package, azimuth_deg=state["azimuth_deg"], elevation_deg=state["elevation_deg"],
                vertical_exaggeration=state["vertical_exaggeration"]):
            self._viewer.add_image(data, **kwargs)
        self._adopt(package)
        return package

    def _adopt(self, package):
        self.package = package
        s = package.surface
        self.package_label.value = (f"{s.surface_id}: {s.shape[0]} x {s.shape[1]} px of "
                                    f"{s.pixel_size_m:g} m")
        _show_scale_bar(self._viewer)
        self.update_shading()
        self._viewer.reset_view()

    def _adopt_from_layers(self):
        """Take over a package that the reader already put into the viewer."""
        for layer in list(self._viewer.layers):
            info = getattr(layer, "metadata", {}).get(METADATA_KEY)
            if info and info.get("role") == "hillshade" and self.package is None:
                self._guard(self._adopt_from_path, info)
            if info:
                layer.events.visible.connect(self._on_layer_visibility)

    def _on_layer_inserted(self, event):
        layer = event.value
        info = getattr(layer, "metadata", {}).get(METADATA_KEY)
        if info and info.get("role") == "hillshade" and (
                self.package is None or str(self.package.dem_path) != info["dem_path"]):
            if self.session is not None:
                return  # a session is running: never swap its surface under it
            self._guard(self._adopt_from_path, info)
        if info:
            layer.events.visible.connect(self._on_layer_visibility)

    def _adopt_from_path(self, info):
        # For a package the pixel size comes from surface.json again; for a bare DEM it is
        # the one the reader was given.
        self._adopt(load_package(info["dem_path"], pixel_size_m=info["pixel_size_m"]))

    # ------------------------------------------------------------ display
    def update_shading(self):
        """Recompute the hillshade from the controls and set its contrast."""
        if self.package is None or HILLSHADE_LAYER not in self._viewer.layers:
            return
        state = self._input_state()
        shade = hillshade(self.package.elevation_m, self._pixel_size_m,
                          azimuth_deg=state["azimuth_deg"], elevation_deg=state["elevation_deg"],
                          vertical_exaggeration=state["vertical_exaggeration"],
                          periodic=self.package.surface.periodic)
        layer = self._viewer.layers[HILLSHADE_LAYER]
        layer.data = shade
        clip = state["contrast_clip_percent"]
        lo, hi = np.percentile(shade, [clip, 100.0 - clip])
        if not hi > lo:
            lo, hi = 0.0, 1.0
        layer.contrast_limits_range = (0.0, 1.0)
        layer.contrast_limits = (float(lo), float(hi))

    def _on_elevation_toggled(self):
        if ELEVATION_LAYER in self._viewer.layers:
            self._viewer.layers[ELEVATION_LAYER].visible = bool(self.elevation_check.value)

    def _on_layer_visibility(self, event=None):
        if ELEVATION_LAYER in self._viewer.layers:
            self.elevation_check.value = self._viewer.layers[ELEVATION_LAYER].visible

    # ------------------------------------------------------------ session
    def start_session(self, counter=None):
        """Start or resume the session of `counter` (default: the Counter field)."""
        if self.package is None:
            raise UserError("package: open a counting package (dem.tif + surface.json) first")
        if counter is not None:
            self.counter_edit.value = counter
        counter = self._input_state()["counter"]
        if self.session is not None:
            if self.session.counter == counter:
                return self.session
            self.session.close()
        self.session = CountingSession.open(self.package.surface, counter, self.package.directory)
        self.counter_edit.enabled = False
        self._ensure_layers()
        self._bind_keys()
        self.set_tool(self.tool_combo.value)
        self._refresh()
        n = len(self.session)
        self._report(f"session of {counter}: {n} mark{'s' * (n != 1)} in "
                     f"{self.session.counts_path.name}; every change is saved at once")
        return self.session

    def _ensure_layers(self):
        if MARKS_LAYER not in self._viewer.layers:
            self.marks_layer = self._viewer.add_points(
                np.empty((0, 2)), name=MARKS_LAYER, size=1.0, face_color=[0, 0, 0, 0],
                border_color=[MARK_COLOUR], border_width=0.06, border_width_is_relative=True,
                symbol="disc", units=("m", "m"))
            self.marks_layer.mouse_drag_callbacks.append(self._on_mouse_drag)
            self.marks_layer.mouse_move_callbacks.append(self._on_mouse_move)
        self.marks_layer = self._viewer.layers[MARKS_LAYER]
        if GUIDE_LAYER not in self._viewer.layers:
            self.guide_layer = self._viewer.add_points(
                np.empty((0, 2)), name=GUIDE_LAYER, size=1.0, face_color=[0, 0, 0, 0],
                border_color=[GUIDE_COLOUR], border_width=0.04, border_width_is_relative=True,
                symbol="disc", opacity=0.8, units=("m", "m"))
        self.guide_layer = self._viewer.layers[GUIDE_LAYER]
        self._viewer.layers.selection.active = self.marks_layer

    def _refresh(self):
        """Copy the session's marks, the selection and the guides into the layers."""
        if self.marks_layer is None or self.session is None:
            return
        marks = self.session.marks
        if self.selected_id is not None and self.selected_id not in {m.mark_id for m in marks}:
            self.selected_id = None
        if marks:
            data = np.array([[m.y_m, m.x_m] for m in marks])
            sizes = np.array([m.diameter_m for m in marks])
            colours = [SELECTED_COLOUR if m.mark_id == self.selected_id else
                       SMALL_MARK_COLOUR if self.session.is_below_smallest(m.diameter_m) else
                       MARK_COLOUR for m in marks]
            self.marks_layer.data = data
            self.marks_layer.size = sizes
            self.marks_layer.border_color = colours
        else:
            self.marks_layer.data = np.empty((0, 2))
        self.marks_layer.selected_data = set()
        self._refresh_guides()
        self.undo_button.enabled = self.session.can_undo
        self.redo_button.enabled = self.session.can_redo
        self.delete_button.enabled = self.selected_id is not None

    def _refresh_guides(self):
        if self.guide_layer is None or self.session is None:
            return
        pts, sizes = [], []
        if self._cursor_m is not None and self.tool in ("rim", "drag") and self._preview is None:
            pts.append(self._cursor_m)
            sizes.append(self.session.surface.min_countable_diameter_m)
        for y, x in self._rim_points_m:
            pts.append((y, x))
            sizes.append(2.0 * self._pixel_size_m)
        if self._preview is not None:
            pts.append(self._preview[:2])
            sizes.append(max(self._preview[2], 1e-9))
        self.guide_layer.data = np.array(pts) if pts else np.empty((0, 2))
        if pts:
            self.guide_layer.size = np.array(sizes)

    def _on_destroyed(self, *args):
        self.release()

    def release(self):
        """Release key bindings and close the session (its time is saved)."""
        for target, key, previous in reversed(self._bound_keys):
            try:
                target.bind_key(key, previous, overwrite=True)
            except (RuntimeError, ValueError, TypeError):
                pass
        self._bound_keys.clear()
        if self.session is not None:
            self.session.close()

    # ------------------------------------------------------------ keys
    def key_bindings(self) -> dict:
        """Key -> handler, as bound on the viewer and on the marks layer."""
        return {
            "R": lambda *_: self.set_tool("rim"),
            "D": lambda *_: self.set_tool("drag"),
            "E": lambda *_: self.set_tool("edit"),
            "Z": lambda *_: self.set_tool("pan"),
            "Escape": lambda *_: self.cancel_gesture(),
            "Delete": lambda *_: self._guard(self.delete_selected),
            "Backspace": lambda *_: self._guard(self.delete_selected),
            "Control-Z": lambda *_: self._guard(self.undo),
            "Control-Shift-Z": lambda *_: self._guard(self.redo),
            "Space": self._hold_to_pan,
        }

    def _hold_to_pan(self, *_):
        """While Space is held the mouse pans, whatever the tool (napari's own hold-to-pan
        does nothing here: the marks layer is always in napari's pan_zoom mode)."""
        self._panning = True
        if self.marks_layer is not None:
            self.marks_layer.mouse_pan = True
        yield
        self._panning = False
        if self.marks_layer is not None:
            self.marks_layer.mouse_pan = self.tool == "pan"

    def _bind_keys(self):
        if self._bound_keys:
            return
        for key, func in self.key_bindings().items():
            # The marks layer's own keymap comes first in napari's chain, so bind there
            # too, or napari's Points shortcuts (Delete, Z, ...) would shadow ours.
            for target in (self._viewer, self.marks_layer):
                previous = target.bind_key(key, func, overwrite=True)
                self._bound_keys.append((target, key, previous))

    # ------------------------------------------------------------ tools and edits
    def set_tool(self, tool):
        """Switch tool: ``rim``, ``drag``, ``edit`` or ``pan``."""
        if tool not in TOOLS:
            raise UserError(f"tool: must be one of {', '.join(TOOLS)} (got {tool!r})")
        self.tool = tool
        if self.tool_combo.value != tool:
            self.tool_combo.value = tool
        self.cancel_gesture()
        if self.marks_layer is not None:
            self._viewer.layers.selection.active = self.marks_layer
            self.marks_layer.mode = "pan_zoom"
            self.marks_layer.mouse_pan = tool == "pan"
        self._report(f"tool: {TOOLS[tool]}")

    def cancel_gesture(self):
        """Drop the gesture in progress (rim clicks, drag preview)."""
        self._rim_points_m.clear()
        self._preview = None
        self._refresh_guides()

    def undo(self):
        """Undo the last change."""
        if self.session is not None and self.session.undo() is not None:
            self._refresh()

    def redo(self):
        """Redo the last undone change."""
        if self.session is not None and self.session.redo() is not None:
            self._refresh()

    def delete_selected(self):
        """Delete the selected mark."""
        if self.session is not None and self.selected_id is not None:
            self.session.delete(self.selected_id)
            self.selected_id = None
            self._refresh()

    def select(self, mark_id):
        """Select a mark (or none) and show its confidence."""
        self.selected_id = mark_id
        if mark_id is not None:
            conf = self.session.mark(mark_id).confidence
            self._setting_confidence = True
            try:
                self.confidence_check.value = conf is not None
                if conf is not None:
                    self.confidence_spin.value = conf
            finally:
                self._setting_confidence = False
        self._refresh()

    def _on_confidence_changed(self):
        if getattr(self, "_setting_confidence", False):
            return
        if self.session is not None and self.selected_id is not None:
            self.session.set_confidence(self.selected_id, self._input_state()["confidence"])
            self._refresh()

    def add_mark(self, centre_y_m, centre_x_m, diameter_m):
        """Add a mark through the session, with the confidence control, and warn if small."""
        mark = self.session.add(centre_x_m, centre_y_m, diameter_m,
                                confidence=self._input_state()["confidence"])
        self.selected_id = None
        self._refresh()
        if self.session.is_below_smallest(diameter_m):
            self._report(
                f"mark {mark.mark_id}: {diameter_m:.1f} m is below the smallest countable size "
                f"{self.session.surface.min_countable_diameter_m:.1f} m (kept; undo with Ctrl-Z)",
                warning=True)
        else:
            self._report(f"mark {mark.mark_id}: D = {diameter_m:.1f} m saved "
                         f"({len(self.session)} marks)")
        return mark

    # ------------------------------------------------------------ gestures
    def press(self, position_m):
        """Mouse press at world position ``(y_m, x_m)``."""
        y, x = float(position_m[0]), float(position_m[1])
        if self.session is None:
            raise UserError("counter: enter your name and press 'Start / resume session' first")
        self.session.touch()
        if self.tool == "rim":
            self._rim_points_m.append((y, x))
            if len(self._rim_points_m) == 3:
                pts = list(self._rim_points_m)
                self._rim_points_m.clear()
                self._refresh_guides()
                cy, cx, d = circle_through_three_points(*pts)
                return self.add_mark(cy, cx, d)
            self._refresh_guides()
        elif self.tool == "drag":
            self._drag_start = (y, x)
            self._preview = (y, x, 0.0)
            self._refresh_guides()
        elif self.tool == "edit":
            tol_m = 2.0 * self._pixel_size_m
            mark_id = self.session.find_mark(y, x, tolerance_m=tol_m)
            self._edit = None
            self.select(mark_id)
            if mark_id is not None:
                m = self.session.mark(mark_id)
                radius_m = m.diameter_m / 2.0
                dist_m = self.session.distance_m(y, x, m.y_m, m.x_m)
                on_rim = abs(dist_m - radius_m) <= max(RIM_GRAB_FRACTION * radius_m, tol_m)
                self._edit = ("resize" if on_rim else "move", mark_id, y - m.y_m, x - m.x_m)
        return None

    def drag(self, position_m):
        """Mouse move with the button held, at world position ``(y_m, x_m)``."""
        y, x = float(position_m[0]), float(position_m[1])
        if self.session is None:
            return
        if self.tool == "drag" and self._preview is not None:
            self._preview = circle_from_centre_and_rim(self._drag_start, (y, x))
            self._refresh_guides()
        elif self.tool == "edit" and getattr(self, "_edit", None):
            kind, mark_id, dy, dx = self._edit
            m = self.session.mark(mark_id)
            if kind == "move":
                self._preview = (y - dy, x - dx, m.diameter_m)
            else:
                self._preview = (m.y_m, m.x_m, 2.0 * self.session.distance_m(y, x, m.y_m, m.x_m))
            self._refresh_guides()

    def release_at(self, position_m):
        """Mouse release at world position ``(y_m, x_m)``: completes drags and edits."""
        y, x = float(position_m[0]), float(position_m[1])
        if self.session is None:
            return None
        result = None
        try:
            if self.tool == "drag" and self._preview is not None:
                cy, cx, d = circle_from_centre_and_rim(self._drag_start, (y, x))
                self._preview = None
                if d < self._pixel_size_m:   # a click, not a drag: nothing to mark
                    self._refresh_guides()
                    return None
                result = self.add_mark(cy, cx, d)
            elif self.tool == "edit" and getattr(self, "_edit", None):
                kind, mark_id, dy, dx = self._edit
                self._edit = None
                self._preview = None
                m = self.session.mark(mark_id)
                if kind == "move":
                    if math.hypot(y - dy - m.y_m, x - dx - m.x_m) > 0.0:
                        result = self.session.move(mark_id, x - dx, y - dy)
                else:
                    d = 2.0 * self.session.distance_m(y, x, m.y_m, m.x_m)
                    if d != m.diameter_m:
                        result = self.session.resize(mark_id, d)
                self._refresh()
        finally:
            self._preview = None
            self._refresh_guides()
        return result

    def _on_mouse_drag(self, layer, event):
        """napari drag callback on the marks layer: press, moves, release."""
        if (self.tool == "pan" or getattr(self, "_panning", False)
                or getattr(event, "button", 1) not in (1, None)):
            return
        self._guard(self.press, event.position[-2:])
        yield
        while event.type == "mouse_move":
            self._guard(self.drag, event.position[-2:])
            yield
        self._guard(self.release_at, event.position[-2:])

    def _on_mouse_move(self, layer, event):
        """napari move callback: the guide ring of the smallest countable size follows the cursor."""
        self._cursor_m = tuple(float(v) for v in event.position[-2:])
        if self.tool in ("rim", "drag"):
            self._refresh_guides()

    # ------------------------------------------------------------ exports
    def export(self, path):
        """Export to `path`: ``.diam`` for craterstats, anything else as a counts CSV."""
        if self.session is None:
            raise UserError("export: start a session first")
        path = Path(path)
        if path.suffix.lower() == ".diam":
            out = export_diam(self.session, path)
        else:
            out = export_counts(self.session, path)
        self._report(f"exported {len(self.session)} marks to {out}")
        return out

    def _ask_save_path(self, suffix, title):
        from qtpy.QtWidgets import QFileDialog

        default = str(self.session.directory / f"counts-{self.session.counter}{suffix}")
        path, _ = QFileDialog.getSaveFileName(self.native, title, default)
        return path or None

    def _on_export_csv(self):
        if self.session is None:
            raise UserError("export: start a session first")
        path = self._ask_save_path("-export.csv", "Export counts CSV")
        if path:
            self.export(path)

    def _on_export_diam(self):
        if self.session is None:
            raise UserError("export: start a session first")
        path = self._ask_save_path(".diam", "Export craterstats .diam")
        if path:
            self.export(path)


def _show_scale_bar(viewer):
    """Show napari's scale bar; world units are metres (the layers carry ``units='m'``)."""
    overlays = getattr(getattr(viewer, "canvas", None), "overlays", None)
    bar = getattr(overlays, "scale_bar", None)
    if bar is None:  # napari < 0.9: the bar lives on the viewer and takes a unit
        bar = viewer.scale_bar
        bar.unit = "m"
    bar.visible = True


def open_in_viewer(path, *, counter=None, viewer=None, pixel_size_m=None):
    """Open `path` in a viewer with the counting widget docked; start a session if `counter`.

    Used by ``ctem count``; tests pass ``make_napari_viewer()`` as `viewer`.

    Returns
    -------
    viewer, widget
    """
    if viewer is None:
        import napari

        viewer = napari.Viewer(title="ctem count")
    widget = CountingWidget(viewer)
    viewer.window.add_dock_widget(widget, name="Crater counting", area="right")
    widget.load_package(path, pixel_size_m=pixel_size_m)
    if counter:
        widget.start_session(counter)
    return viewer, widget
