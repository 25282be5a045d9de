"""napari dock widget: turns viewer events into :class:`counting.gestures.Gestures` calls.

A thin adapter. Every decision about marks (validation, wrapping, undo, saving) is made
by the session; what a press, drag or key does by :mod:`counting.gestures`; file formats
by :mod:`counting.io`; the shading by :mod:`counting.hillshade`; sizes are written by
:mod:`counting.units`. This module owns only layers, controls, the binding of mouse and
keys, and the guards that keep napari's own Points tools away from the marks. napari's
world coordinates are ``(y, x)`` [m]; they are swapped to ``(x, y)`` here, at the edge.

Keys (bound in code on the viewer and on the marks layer, released when the widget
closes): see :data:`KEYS` and docs/counting.md.
"""

from __future__ import annotations

import contextlib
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

from counting._reader import ELEVATION_LAYER, HILLSHADE_LAYER, METADATA_KEY, package_layer_data
from counting.gestures import TOOLS, Change, Gestures, preview_size_text, zoom_warning
from counting.hillshade import HillshadeRenderer, contrast_limits
from counting.io import export_counts, export_diam, export_scc, load_package
from counting.session import CRATER_CLASSES, CountingSession, min_countable_diameter_m
from counting.units import format_area, format_length
from ctem.errors import UserError

MARKS_LAYER = "crater marks"
GUIDE_LAYER = "guide"
AREA_LAYER = "counting area"

#: Colours [RGBA].
MARK_COLOUR = (1.0, 0.85, 0.0, 1.0)
SMALL_MARK_COLOUR = (1.0, 0.45, 0.0, 1.0)
SELECTED_COLOUR = (0.0, 1.0, 1.0, 1.0)
GUIDE_COLOUR = (0.4, 1.0, 0.4, 0.9)
AREA_COLOUR = (0.3, 0.6, 1.0, 1.0)

#: Ring line width [screen px], the same at every zoom and for every size.
RING_WIDTH_PX = 2.0
#: Smallest drawn ring [screen px]: marks and the guide stay visible when zoomed out.
MIN_RING_PX = 7.0
#: A press this close to a ring, in screen pixels, still picks its mark (edit tool).
GRAB_PX = 4.0
#: Width of the dock [px]: fixed, so that no message can resize the canvas.
DOCK_WIDTH_PX = 360
#: Waits before the expensive updates run, after the last change [ms].
SHADING_DEBOUNCE_MS = 60
#: The table and the SFD/R-plot panel follow once the counter pauses this long [ms]: the
#: panel's redraw blocks the window for 0.1-0.4 s, so never between two quick marks.
PANEL_DEBOUNCE_MS = 1000

#: Confidence keys: key -> confidence (0 clears it).
CONFIDENCE_KEYS = {"1": 0.2, "2": 0.4, "3": 0.6, "4": 0.8, "5": 1.0, "0": None}
#: Class keys: key -> class (X clears it).
CLASS_KEYS = {"F": "fresh", "W": "degraded", "G": "ghost", "S": "secondary", "X": None}
#: napari Points keys with no use here: bound to a message so they do nothing else.
BLOCKED_KEYS = ("Control-A", "Shift-A", "Control-C", "Control-V", "T", "Q")
NO_NAPARI_TOOLS = ("napari's own point tools are off here: mark with R or D, edit with E, "
                   "delete with Del")

#: What napari's status bar says while counting (instead of the Points layer's help).
HELP_TEXT = ("R rim clicks, D drag, E edit, A area, Z pan; N/P next/previous; 1-5 confidence; "
             "F W G S class; Ctrl-Z undo")

#: Class choices of the panel: (label, value).
CLASS_CHOICES = [("(none)", "")] + [(c, c) for c in CRATER_CLASSES]


def _cheap_refresh_kwargs():
    """``Layer.refresh`` arguments that skip the thumbnail and the extent, where napari
    has them (0.6+): the guide changes with every mouse move, and neither matters for it."""
    import inspect

    from napari.layers import Layer

    names = inspect.signature(Layer.refresh).parameters
    return {k: False for k in ("thumbnail", "extent") if k in names}


_CHEAP_REFRESH = _cheap_refresh_kwargs()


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
        self.gestures = None
        self.marks_layer = None
        self.guide_layer = None
        self.area_layer = None
        self._renderer = None
        self._bound_keys: list[tuple[object, str, object]] = []
        self._writing_layers = False
        self._adding_layers = False
        self._shown = None          # what the marks layer shows (see _refresh)
        self._guide_key = None
        self._ring_width_m = 1.0    # RING_WIDTH_PX in world units at the current zoom
        self._panning = False
        self._last_canvas_size = None
        self._released = False

        self.package_label = Label(label="Package", value="(none: open a package or DEM)")
        self.counter_edit = LineEdit(label="Counter")
        self.start_button = PushButton(text="Start / resume session")
        self.tool_combo = ComboBox(label="Tool", choices=[(v, k) for k, v in TOOLS.items()],
                                   value="rim")
        self.confidence_check = CheckBox(text="record", value=False,
                                         tooltip="keys 1-5: confidence 0.2-1.0; 0 clears it")
        self.confidence_spin = FloatSpinBox(min=0.0, max=1.0, step=0.2, value=1.0)
        self.class_combo = ComboBox(label="Class (F W G S, X)", choices=CLASS_CHOICES, value="")
        self.undo_button = PushButton(text="Undo", tooltip="Ctrl-Z")
        self.redo_button = PushButton(text="Redo", tooltip="Ctrl-Shift-Z")
        self.delete_button = PushButton(text="Delete", tooltip="Del: the selected mark")
        self.clear_area_button = PushButton(text="Whole surface as counting area")
        self.azimuth_slider = FloatSlider(label="Sun azimuth [deg]", min=0.0, max=360.0,
                                          value=315.0)
        self.sun_elevation_slider = FloatSlider(label="Sun elevation [deg]", min=1.0, max=90.0,
                                                value=45.0)
        self.exaggeration_spin = FloatSpinBox(label="Vertical exaggeration", min=0.0, max=100.0,
                                              step=0.5, value=1.0)
        self.contrast_spin = FloatSpinBox(label="Contrast clip [%]", min=0.0, max=20.0, step=0.5,
                                          value=0.5)
        self.elevation_check = CheckBox(text="raw elevation", value=False)
        self.ids_check = CheckBox(text="mark ids", value=True)
        self.export_csv_button = PushButton(text="CSV…")
        self.export_diam_button = PushButton(text=".diam…")
        self.export_scc_button = PushButton(text=".scc…")
        self.readout_label = Label(label="Cursor", value="")
        self.count_label = Label(label="Marks", value="")
        self.status_label = Label(label="Status", value="")

        def row(label, *widgets):
            """Widgets side by side on one labelled line of the dock."""
            return Container(widgets=list(widgets), layout="horizontal", labels=False,
                             label=label)

        self.extend([
            self.package_label, self.counter_edit, self.start_button, self.tool_combo,
            row("Confidence (1-5)", self.confidence_check, self.confidence_spin), self.class_combo,
            row("Edit (Ctrl-Z, Del)", self.undo_button, self.redo_button, self.delete_button),
            self.clear_area_button, self.azimuth_slider,
            self.sun_elevation_slider, self.exaggeration_spin, self.contrast_spin,
            row("Show", self.elevation_check, self.ids_check),
            row("Export", self.export_csv_button, self.export_diam_button, self.export_scc_button),
            self.readout_label, self.count_label, self.status_label,
        ])
        for container in self:
            if isinstance(container, Container):
                container.margins = (0, 0, 0, 0)
        self._build_fixed_layout()
        self.start_button.changed.connect(lambda: self._guard(self.start_session))
        self.tool_combo.changed.connect(lambda value: self._guard(self.set_tool, value))
        self.undo_button.changed.connect(lambda: self._guard(self.undo))
        self.redo_button.changed.connect(lambda: self._guard(self.redo))
        self.delete_button.changed.connect(lambda: self._guard(self.delete_selected))
        self.clear_area_button.changed.connect(lambda: self._guard(self.clear_area))
        self.confidence_spin.changed.connect(lambda: self._guard(self._on_confidence_changed))
        self.confidence_check.changed.connect(lambda: self._guard(self._on_confidence_changed))
        self.class_combo.changed.connect(lambda: self._guard(self._on_class_changed))
        for w in (self.azimuth_slider, self.sun_elevation_slider, self.exaggeration_spin,
                  self.contrast_spin):
            w.changed.connect(self._schedule_shading)
        self.elevation_check.changed.connect(lambda: self._on_elevation_toggled())
        self.ids_check.changed.connect(lambda: self._refresh())
        self.export_csv_button.changed.connect(lambda: self._guard(self._on_export, ".csv"))
        self.export_diam_button.changed.connect(lambda: self._guard(self._on_export, ".diam"))
        self.export_scc_button.changed.connect(lambda: self._guard(self._on_export, ".scc"))
        viewer.layers.events.inserted.connect(self._on_layer_inserted)
        viewer.layers.events.removed.connect(self._on_layer_removed)
        viewer.layers.selection.events.active.connect(self._on_active_changed)
        viewer.events.help.connect(self._show_help, position="last")
        viewer.camera.events.zoom.connect(self._on_zoom)
        self.native.destroyed.connect(self._on_destroyed)
        self._watch_canvas_resize()
        self._adopt_from_layers()

    # ------------------------------------------------------------ layout
    def _build_fixed_layout(self):
        """A dock of fixed width with wrapping labels, the table and the live panel."""
        from qtpy.QtCore import QTimer

        from counting._panel import MarksTable, SfdPanel

        for label in (self.package_label, self.readout_label, self.count_label, self.status_label):
            label.native.setWordWrap(True)
        line_px = self.status_label.native.fontMetrics().height()
        # Room for the longest messages (three wrapped lines), so that none resizes the dock.
        for label in (self.package_label, self.readout_label, self.status_label):
            label.native.setMinimumHeight(3 * line_px + 6)
        self.count_label.native.setMinimumHeight(2 * line_px)
        self.table = MarksTable(on_pick=lambda mark_id: self._guard(self.centre_on, mark_id))
        self.panel = SfdPanel()
        self.native.layout().addWidget(self.table.view)
        self.native.layout().addWidget(self.panel.canvas)
        self.native.setFixedWidth(DOCK_WIDTH_PX)
        self._shading_timer = QTimer(self.native)
        self._shading_timer.setSingleShot(True)
        self._shading_timer.setInterval(SHADING_DEBOUNCE_MS)
        self._shading_timer.timeout.connect(lambda: self._guard(self.update_shading))
        self._panel_timer = QTimer(self.native)
        self._panel_timer.setSingleShot(True)
        self._panel_timer.setInterval(PANEL_DEBOUNCE_MS)
        self._panel_timer.timeout.connect(self.update_panel)

    def _watch_canvas_resize(self):
        canvas = getattr(getattr(self._viewer.window, "_qt_viewer", None), "canvas", None)
        scene = getattr(canvas, "_scene_canvas", None)
        if scene is not None:
            scene.events.resize.connect(self._on_canvas_resized)
            self._last_canvas_size = tuple(scene.size)

    def _on_canvas_resized(self, event=None):
        """Keep the same part of the surface in view when the window is resized."""
        size = tuple(event.size) if event is not None else None
        old = self._last_canvas_size
        self._last_canvas_size = size
        if self.package is None or not old or not size or min(old) <= 0 or min(size) <= 0:
            return
        ratio = min(size[0] / old[0], size[1] / old[1])
        if ratio > 0 and ratio != 1.0:
            self._viewer.camera.zoom = self._viewer.camera.zoom * ratio

    # ------------------------------------------------------------ small helpers
    def _guard(self, func, *args):
        """Run a handler; show a UserError in the status line (no pop-up)."""
        try:
            return func(*args)
        except UserError as exc:
            self._report(str(exc), warning=True)
            return None

    def _report(self, message, *, warning=False):
        _set_style(self.status_label, "color: #ff9a3c" if warning else "")
        self.status_label.value = message
        self._viewer.status = message

    @property
    def _pixel_size_m(self):
        return self.package.surface.pixel_size_m

    @property
    def tool(self):
        return self.gestures.tool if self.gestures is not None else self.tool_combo.value

    @property
    def selected_id(self):
        return self.gestures.selected_id if self.gestures is not None else None

    def _screen_px_per_m(self):
        return float(self._viewer.camera.zoom)

    # ------------------------------------------------------------ package
    def load_package(self, path, *, pixel_size_m=None):
        """Open a package or DEM (refusing truth, see :func:`counting.io.load_package`)."""
        package = load_package(path, pixel_size_m=pixel_size_m)
        for name in (HILLSHADE_LAYER, ELEVATION_LAYER):
            if name in self._viewer.layers:
                self._viewer.layers.remove(name)
        self.package = package
        for data, kwargs, _kind in package_layer_data(
                package, azimuth_deg=self.azimuth_slider.value,
                elevation_deg=self.sun_elevation_slider.value,
                vertical_exaggeration=self.exaggeration_spin.value):
            self._viewer.add_image(data, **kwargs)
        self._adopt(package)
        return package

    def _adopt(self, package):
        self.package = package
        s = package.surface
        self._renderer = HillshadeRenderer(package.elevation_m, s.pixel_size_m, periodic=s.periodic)
        self.package_label.value = (f"{s.surface_id}: {s.shape[0]} x {s.shape[1]} px of "
                                    f"{format_length(s.pixel_size_m)}; smallest countable "
                                    f"{format_length(min_countable_diameter_m(s))}")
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
        if layer in (self.marks_layer, self.guide_layer, self.area_layer):
            self._hide_napari_controls(layer)
            return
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

    # ------------------------------------------------------------ guards on napari's tools
    def _on_layer_removed(self, event):
        """The trash button (or any removal) of a layer of ours: put it straight back."""
        layer = event.value
        if self._released or self.session is None:
            return
        if layer in (self.marks_layer, self.guide_layer, self.area_layer):
            # A counter's trash click removes one layer; more than three removals before
            # the event loop runs again is the viewer closing (or clearing) its layers:
            # then the session is closed instead of fighting it.
            self._readds = getattr(self, "_readds", 0) + 1
            if self._readds > 3:
                self.release()
                return
            from qtpy.QtCore import QTimer

            if self._readds == 1:
                QTimer.singleShot(0, self._reset_readds)
            self._viewer.layers.append(layer)
            QTimer.singleShot(0, self._select_marks_only)     # once napari's removal is over
            self._report(f"'{layer.name}' cannot be removed while you count; your "
                         f"{len(self.session)} marks are all saved in {self.session.counts_path.name}",
                         warning=True)

    def _reset_readds(self):
        self._readds = 0

    def _on_active_changed(self, event=None):
        """Keep the marks layer active, so that the mouse and keys always reach the session.

        The marks layer is selected again once napari has finished the selection it is
        making (the next turn of the event loop, before any further mouse or key event):
        selecting it from inside napari's own selection event left napari's layer list
        showing the layer napari had picked as selected (the guide and the counting area
        looked selected after the start).
        """
        if self._released or self.session is None or self.marks_layer is None \
                or self._adding_layers:
            return
        if self._viewer.layers.selection.active is not self.marks_layer:
            from qtpy.QtCore import QTimer

            QTimer.singleShot(0, self._select_marks_only)

    def _select_marks_only(self):
        """The marks layer the only selected and the active layer (model and layer list)."""
        if self._released or self.marks_layer is None or self.marks_layer not in self._viewer.layers:
            return
        selection = self._viewer.layers.selection
        if set(selection) != {self.marks_layer}:
            selection.select_only(self.marks_layer)
        if selection.active is not self.marks_layer:
            selection.active = self.marks_layer

    def _on_layer_mode(self, event=None):
        """napari's add, select or transform mode on a layer of ours: back to pan_zoom."""
        layer = getattr(event, "source", None)
        for ours in (self.marks_layer, self.guide_layer, self.area_layer):
            if ours is not None and ours.mode != "pan_zoom" and (layer is None or layer is ours):
                ours.mode = "pan_zoom"
                self._report(NO_NAPARI_TOOLS, warning=True)
        self._show_help()

    def _show_help(self, event=None):
        """Our keys, not napari's Points help ("use <2> for add points, ..."), in the status bar.

        napari writes a layer's help from its mode (on every mode change, after the
        layer's own handlers) and copies the active layer's help into the viewer's (on a
        selection, a mode change, a cursor move); both are put back here, at each of those.
        """
        if self._released or self.session is None or self.marks_layer is None:
            return
        for ours in (self.marks_layer, self.guide_layer, self.area_layer):
            if ours is not None and ours.help != HELP_TEXT:
                ours.help = HELP_TEXT
        if self._viewer.help != HELP_TEXT:
            self._viewer.help = HELP_TEXT

    def _on_layer_data(self, event=None):
        """A change of a layer's points that did not come from the session: undo it."""
        if self._writing_layers or getattr(event, "action", "changed") not in ("added", "removed",
                                                                                 "changed"):
            return
        self._report(NO_NAPARI_TOOLS, warning=True)
        self._refresh(rewrite=True)

    def _protect(self, layer):
        # "last": after napari's own handler, which rewrites the layer's help from its mode.
        layer.events.mode.connect(self._on_layer_mode, position="last")
        layer.events.help.connect(self._show_help, position="last")
        layer.events.data.connect(self._on_layer_data)
        layer.editable = True      # napari sets it; only pan_zoom is ever reached
        self._hide_napari_controls(layer)

    def _hide_napari_controls(self, layer):
        """Hide what means nothing to a counter in napari's controls of `layer`."""
        controls = getattr(getattr(self._viewer.window, "_qt_viewer", None), "controls", None)
        widget = getattr(controls, "widgets", {}).get(layer) if controls is not None else None
        if widget is None:
            return
        for name, value in vars(widget).items():
            if name.endswith("_control") and name != "_opacity_blending_controls":
                for row in value.get_widget_controls():
                    for w in row:
                        w.setVisible(False)
            if name.endswith("_button"):
                value.setVisible(False)

    # ------------------------------------------------------------ display
    def _schedule_shading(self, *_):
        self._shading_timer.start()

    def update_shading(self):
        """Re-light the hillshade from the controls and set its contrast."""
        if self.package is None or HILLSHADE_LAYER not in self._viewer.layers:
            return
        shade = self._renderer.render(azimuth_deg=self.azimuth_slider.value,
                                      elevation_deg=self.sun_elevation_slider.value,
                                      vertical_exaggeration=self.exaggeration_spin.value)
        layer = self._viewer.layers[HILLSHADE_LAYER]
        layer.data = shade
        layer.contrast_limits_range = (0.0, 1.0)
        layer.contrast_limits = contrast_limits(shade, self.contrast_spin.value)
        self._save_ui_state()

    def _on_elevation_toggled(self):
        if ELEVATION_LAYER in self._viewer.layers:
            self._viewer.layers[ELEVATION_LAYER].visible = bool(self.elevation_check.value)

    def _on_layer_visibility(self, event=None):
        if ELEVATION_LAYER in self._viewer.layers:
            self.elevation_check.value = self._viewer.layers[ELEVATION_LAYER].visible

    def _on_zoom(self, event=None):
        """Ring widths stay RING_WIDTH_PX on screen; warn when zoomed out too far."""
        if self.marks_layer is None:
            return
        world_per_px = 1.0 / max(self._screen_px_per_m(), 1e-300)
        self._ring_width_m = RING_WIDTH_PX * world_per_px
        for layer in (self.marks_layer, self.guide_layer):
            if len(layer.data):
                with self._batched(layer):
                    layer.border_width = self._ring_width_m
        if self._shown is not None:
            self._shown["ring"] = self._ring_width_m
        self._writing_layers = True
        try:
            self.area_layer.edge_width = self._ring_width_m
        finally:
            self._writing_layers = False
        if self.gestures is not None:
            self.gestures.grab_tolerance_m = GRAB_PX * world_per_px
        self._update_readout()

    # ------------------------------------------------------------ session
    def start_session(self, counter=None):
        """Start or resume the session of `counter` (default: the Counter field)."""
        if self.package is None:
            raise UserError("package: open a counting package (dem.tif + surface.json) first")
        if counter is not None:
            self.counter_edit.value = counter
        counter = self.counter_edit.value.strip()
        if self.session is not None:
            if self.session.counter == counter:
                return self.session
            self.session.close()
            self.session = None
        session = CountingSession.open(self.package.surface, counter, self.package.directory,
                                       sidecar_in_background=True)
        self.session = session
        self.gestures = Gestures(session)
        self.counter_edit.enabled = False
        self._ensure_layers()
        self._bind_keys()
        self._restore_ui_state(session.ui_state)
        self._on_zoom()
        self._refresh()
        self.update_panel()
        n = len(session)
        note = f"; {session.history_note}" if session.history_note else ""
        self._report(f"session of {counter}: {n} mark{'s' * (n != 1)} in "
                     f"{session.counts_path.name}; every change is saved at once{note}")
        return session

    def _ensure_layers(self):
        self._adding_layers = True           # napari selects each new layer: not ours to fight
        try:
            self._add_layers()
        finally:
            self._adding_layers = False
        self._select_marks_only()
        self._show_help()

    def _add_layers(self):
        if self.marks_layer is None:
            self.marks_layer = self._viewer.add_points(
                np.empty((0, 2)), name=MARKS_LAYER, size=1.0, face_color=[0, 0, 0, 0],
                border_color=[MARK_COLOUR], border_width=1.0, border_width_is_relative=False,
                symbol="disc", units=("m", "m"), canvas_size_limits=(MIN_RING_PX, 1e6),
                text={"string": "{mark_id}", "anchor": "upper_left", "size": 9,
                      "color": "white"},
                features={"mark_id": np.empty(0, dtype=int)})
            self.marks_layer.mouse_drag_callbacks.append(self._on_mouse_drag)
            self.marks_layer.mouse_move_callbacks.append(self._on_mouse_move)
            self.guide_layer = self._viewer.add_points(
                np.empty((0, 2)), name=GUIDE_LAYER, size=1.0, face_color=[0, 0, 0, 0],
                border_color=[GUIDE_COLOUR], border_width=1.0, border_width_is_relative=False,
                symbol="disc", units=("m", "m"), canvas_size_limits=(MIN_RING_PX, 1e6))
            self.area_layer = self._viewer.add_shapes(
                name=AREA_LAYER, edge_color=[AREA_COLOUR], face_color=[0, 0, 0, 0], edge_width=1.0)
            for layer in (self.marks_layer, self.guide_layer, self.area_layer):
                self._protect(layer)
            # The marks on top, so the mouse reaches them first.
            self._viewer.layers.move(self._viewer.layers.index(self.marks_layer),
                                     len(self._viewer.layers))

    @contextlib.contextmanager
    def _batched(self, layer):
        """Write a layer of ours with napari's events held, then redraw it once.

        Held: the layer's data events (the viewer would re-measure every layer's extent and
        check its dims twice per setter, and our guard would take the write for napari's
        own tools), its refreshes (each setter re-slices and re-uploads every point) and
        its colour events (each would upload the points again). One ``refresh`` at the end
        slices, uploads and redraws once.
        """
        self._writing_layers = True
        try:
            with contextlib.ExitStack() as stack:
                stack.enter_context(layer.events.data.blocker())
                stack.enter_context(layer._block_refresh())
                for name in ("border_color", "face_color", "border_width", "edge_width"):
                    emitter = getattr(layer.events, name, None)
                    if emitter is not None:
                        stack.enter_context(emitter.blocker())
                border = getattr(layer, "_border", None)
                if border is not None:
                    stack.enter_context(border.events.blocker_all())
                yield layer
        finally:
            self._writing_layers = False
        layer.refresh(**_CHEAP_REFRESH if layer is self.guide_layer else {})

    def _refresh(self, *, rewrite=False):
        """Copy the session's marks, the selection, the guides and the area into the layers.

        Only what changed is written (one new mark: one row more, its id text alone
        formatted; a move: the positions; a new selection: the colours), in one redraw
        (:meth:`_batched`). ``rewrite=True`` rewrites everything (after napari's own tools
        touched the layer).
        """
        if self.marks_layer is None or self.session is None:
            return
        self.gestures.forget_missing_selection()
        marks = self.session.marks
        selected = self.gestures.selected_id
        smallest = self.session.min_countable_diameter_m
        layer = self.marks_layer
        n = len(marks)
        ids = np.fromiter((m.mark_id for m in marks), dtype=np.int64, count=n)
        yxd = np.array([(m.y_m, m.x_m, m.diameter_m) for m in marks]).reshape(n, 3)
        colours = np.tile(np.asarray(MARK_COLOUR, dtype=np.float32), (n, 1))
        colours[yxd[:, 2] < smallest] = SMALL_MARK_COLOUR
        colours[ids == (selected if selected is not None else -1)] = SELECTED_COLOUR
        shown = self._shown if not rewrite and self._shown is not None \
            and len(layer.data) == len(self._shown["ids"]) else None
        show_ids = bool(self.ids_check.value)
        with self._batched(layer):
            same_ids = shown is not None and np.array_equal(ids, shown["ids"])
            one_more = (shown is not None and n == len(shown["ids"]) + 1
                        and np.array_equal(ids[:-1], shown["ids"]))
            if shown is None or not np.array_equal(yxd[:, :2], shown["yx"]):
                if one_more:
                    # The new row takes the defaults: its id alone is formatted for the text.
                    layer.feature_defaults = {"mark_id": int(ids[-1])}
                layer.data = yxd[:, :2]
                layer.set_view_slice()          # the text and styles below index the new points
                if not (same_ids or one_more):
                    layer.features = {"mark_id": ids}
            if n and (shown is None or not np.array_equal(yxd[:, 2], shown["d"])):
                layer.size = yxd[:, 2]
            if n and (shown is None or not same_ids or self._ring_width_m != shown["ring"]):
                layer.border_width = self._ring_width_m
            if n and (shown is None or not np.array_equal(colours, shown["colours"])):
                layer.border_color = colours
            if layer.text.visible != show_ids:
                layer.text.visible = show_ids
            if layer.selected_data:
                layer.selected_data = set()
        self._shown = {"ids": ids, "yx": yxd[:, :2].copy(), "d": yxd[:, 2].copy(),
                       "colours": colours, "ring": self._ring_width_m}
        self._refresh_area()
        self._refresh_guides()
        self.undo_button.enabled = self.session.can_undo
        self.redo_button.enabled = self.session.can_redo
        self.delete_button.enabled = selected is not None
        self._update_count()
        self._panel_timer.start()          # the table and the plots follow when idle

    def _refresh_area(self):
        """The counting-area polygon into its Shapes layer (``(y, x)``), edges RING_WIDTH_PX wide."""
        polygon = self.session.area_polygon_m
        shapes = [np.array([(y, x) for x, y in polygon])] if polygon else []
        layer = self.area_layer
        if len(layer.data) == len(shapes) and all(
                np.array_equal(a, b) for a, b in zip(layer.data, shapes)):
            return
        self._writing_layers = True
        try:
            layer.data = []
            if shapes:
                layer.add_polygons(shapes, edge_width=self._ring_width_m,
                                   edge_color=[AREA_COLOUR], face_color=[0, 0, 0, 0])
                layer.selected_data = set()
        finally:
            self._writing_layers = False

    def _refresh_guides(self):
        if self.guide_layer is None or self.gestures is None:
            return
        g = self.gestures
        pts, sizes = [], []
        if g.cursor_m is not None and g.tool in ("rim", "drag") and g.preview is None:
            pts.append(g.cursor_m)
            sizes.append(self.session.min_countable_diameter_m)
        for xy in g.rim_points_m + g.area_vertices_m:
            pts.append(xy)
            sizes.append(2.0 * self._pixel_size_m)
        if g.preview is not None and g.preview[2] > 0:
            pts.append(g.preview[:2])
            sizes.append(g.preview[2])
        data = np.array([(y, x) for x, y in pts]) if pts else np.empty((0, 2))
        key = (data.tobytes(), tuple(sizes), self._ring_width_m)
        if key != self._guide_key:
            self._guide_key = key
            with self._batched(self.guide_layer) as layer:
                layer.data = data
                if pts:
                    layer.set_view_slice()
                    layer.size = np.array(sizes)
                    layer.border_width = self._ring_width_m
        self._update_readout()

    def _update_readout(self):
        if self.package is None:
            return
        g = self.gestures
        parts = []
        if g is not None and g.cursor_m is not None:
            x, y = g.cursor_m
            parts.append(f"x {format_length(x)}, y {format_length(y)}")
        size = preview_size_text(g.preview) if g is not None else ""
        if size:
            parts.append(size)
        parts.append(f"guide ring: {format_length(min_countable_diameter_m(self.package.surface))}")
        warning = zoom_warning(min_countable_diameter_m(self.package.surface),
                               self._screen_px_per_m())
        self.readout_label.value = "; ".join(parts) + (f"\n{warning}" if warning else "")
        _set_style(self.readout_label, "color: #ff9a3c" if warning else "")

    def _update_count(self):
        s = self.session
        inside = len(s.in_area())
        area = "whole surface" if s.area_polygon_m is None else "counting area"
        self.count_label.value = (f"{len(s)} marks; {inside} in the {area} of "
                                  f"{format_area(s.area_m2)}")

    def update_panel(self):
        """Refill the table and redraw the cumulative SFD and R-plot (debounced: runs once
        the counter pauses for PANEL_DEBOUNCE_MS, not inside a gesture)."""
        if self.session is not None:
            self.table.set_rows(self.session.marks)
            self.panel.draw([m.diameter_m for m in self.session.in_area()], self.session.area_m2)

    def _on_destroyed(self, *args):
        self.release()

    def release(self):
        """Save the settings, release key bindings, close the session (time and lock)."""
        if self._released:
            return
        self._released = True
        self._save_ui_state()
        for target, key, previous in reversed(self._bound_keys):
            try:
                target.bind_key(key, previous, overwrite=True)
            except (RuntimeError, ValueError, TypeError):
                pass
        self._bound_keys.clear()
        if self.session is not None:
            self.session.close()

    # ------------------------------------------------------------ settings kept with the session
    def ui_state(self) -> dict:
        """The view and the settings, as kept with the session for the next sitting."""
        cam = self._viewer.camera
        centre = tuple(cam.center)[-2:]
        return {
            "view": {"centre_m": [float(centre[1]), float(centre[0])], "zoom": float(cam.zoom)},
            "lighting": {"azimuth_deg": self.azimuth_slider.value,
                         "elevation_deg": self.sun_elevation_slider.value,
                         "vertical_exaggeration": self.exaggeration_spin.value,
                         "contrast_clip_percent": self.contrast_spin.value,
                         "show_elevation": bool(self.elevation_check.value)},
            "tool": self.tool,
            "confidence": {"record": bool(self.confidence_check.value),
                           "value": self.confidence_spin.value},
            "crater_class": self.class_combo.value or None,
            "show_ids": bool(self.ids_check.value),
        }

    def _save_ui_state(self, *, save=True):
        if self.session is not None and not getattr(self, "_restoring", False):
            self.session.set_ui_state(self.ui_state(), save=save)

    def _restore_ui_state(self, state):
        self._restoring = True
        try:
            light = state.get("lighting", {})
            for widget, key in ((self.azimuth_slider, "azimuth_deg"),
                                (self.sun_elevation_slider, "elevation_deg"),
                                (self.exaggeration_spin, "vertical_exaggeration"),
                                (self.contrast_spin, "contrast_clip_percent")):
                if key in light:
                    widget.value = light[key]
            if "show_elevation" in light:
                self.elevation_check.value = bool(light["show_elevation"])
            conf = state.get("confidence", {})
            if "value" in conf:
                self.confidence_spin.value = conf["value"]
            self.confidence_check.value = bool(conf.get("record", False))
            self.class_combo.value = state.get("crater_class") or ""
            self.ids_check.value = bool(state.get("show_ids", True))
            self._shading_timer.stop()
            self.update_shading()
            self.set_tool(state.get("tool", self.tool_combo.value))
            view = state.get("view")
            if view:
                x, y = view["centre_m"]
                self._viewer.camera.center = (float(y), float(x))
                self._viewer.camera.zoom = float(view["zoom"])
        finally:
            self._restoring = False
        self._sync_new_mark_settings()

    def _sync_new_mark_settings(self):
        if self.gestures is not None:
            self.gestures.new_confidence = (self.confidence_spin.value
                                            if self.confidence_check.value else None)
            self.gestures.new_class = self.class_combo.value or None

    # ------------------------------------------------------------ keys
    def key_bindings(self) -> dict:
        """Key -> handler, as bound on the viewer and on the marks layer."""
        keys = {
            "R": lambda *_: self._guard(self.set_tool, "rim"),
            "D": lambda *_: self._guard(self.set_tool, "drag"),
            "E": lambda *_: self._guard(self.set_tool, "edit"),
            "A": lambda *_: self._guard(self.set_tool, "area"),
            "Z": lambda *_: self._guard(self.set_tool, "pan"),
            "Escape": lambda *_: self.cancel_gesture(),
            "Enter": lambda *_: self._guard(self._apply, "close_area"),
            "Delete": lambda *_: self._guard(self.delete_selected),
            "Backspace": lambda *_: self._guard(self.delete_selected),
            "Control-Z": lambda *_: self._guard(self.undo),
            "Control-Shift-Z": lambda *_: self._guard(self.redo),
            "N": lambda *_: self._guard(self.step_selection, +1),
            "P": lambda *_: self._guard(self.step_selection, -1),
            "=": lambda *_: self._guard(self._apply, "grow", 1.05),
            "-": lambda *_: self._guard(self._apply, "grow", 1.0 / 1.05),
            "Shift-=": lambda *_: self._guard(self._apply, "grow", 1.25),
            "Shift--": lambda *_: self._guard(self._apply, "grow", 1.0 / 1.25),
            "Space": self._hold_to_pan,
        }
        for key, (dx, dy) in {"Left": (-1, 0), "Right": (1, 0), "Up": (0, -1), "Down": (0, 1)}.items():
            keys[key] = lambda *_, dx=dx, dy=dy: self._guard(self._apply, "nudge", dx, dy)
            keys[f"Shift-{key}"] = lambda *_, dx=dx, dy=dy: self._guard(self._apply, "nudge",
                                                                        10 * dx, 10 * dy)
        for key, conf in CONFIDENCE_KEYS.items():
            keys[key] = lambda *_, conf=conf: self._guard(self.set_confidence, conf)
        for key, cls_ in CLASS_KEYS.items():
            keys[key] = lambda *_, cls_=cls_: self._guard(self.set_class, cls_)
        for key in BLOCKED_KEYS:
            keys[key] = lambda *_: self._report(NO_NAPARI_TOOLS, warning=True)
        return keys

    def _hold_to_pan(self, *_):
        """While Space is held the mouse pans, whatever the tool."""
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
            # too, or napari's Points shortcuts (2 = add, Delete, ...) would act instead.
            for target in (self._viewer, self.marks_layer):
                previous = target.bind_key(key, func, overwrite=True)
                self._bound_keys.append((target, key, previous))

    # ------------------------------------------------------------ tools and edits
    def set_tool(self, tool):
        """Switch tool: ``rim``, ``drag``, ``edit``, ``area`` or ``pan``."""
        if tool not in TOOLS:
            raise UserError(f"tool: must be one of {', '.join(TOOLS)} (got {tool!r})")
        if self.tool_combo.value != tool:
            self.tool_combo.value = tool      # comes back here through the combo's signal
            return
        if self.gestures is not None:
            self.gestures.set_tool(tool)
        if self.marks_layer is not None:
            self._select_marks_only()
            self.marks_layer.mode = "pan_zoom"
            self.marks_layer.mouse_pan = tool == "pan"
            self._show_help()
        self._refresh_guides()
        self._save_ui_state()
        self._report(f"tool: {TOOLS[tool]}")

    def cancel_gesture(self):
        """Drop the gesture in progress (rim clicks, drag preview, area vertices)."""
        if self.gestures is not None:
            self.gestures.cancel()
        self._refresh_guides()

    def _apply(self, method, *args):
        """Call a :class:`Gestures` method, then show what it did."""
        if self.gestures is None:
            raise UserError("counter: enter your name and press 'Start / resume session' first")
        change = getattr(self.gestures, method)(*args)
        self._after(change)
        return change

    def step_selection(self, step):
        """Select the next (+1) or previous (-1) mark and centre the view on it."""
        change = self._apply("step_selection", step)
        if change.mark is not None:
            self.centre_on(change.mark.mark_id)
        return change

    def _after(self, change):
        """Refresh the layers and report a saved change in the status line."""
        if change.action is None:
            self._refresh_guides()
            return
        self._refresh()
        self._panel_timer.start()
        mark = change.mark
        if change.action == "add":
            d = mark.diameter_m
            if self.session.is_below_smallest(d):
                self._report(f"mark {mark.mark_id}: D = {format_length(d)} is below the smallest "
                             f"countable size {format_length(self.session.min_countable_diameter_m)}"
                             " (kept; undo with Ctrl-Z)", warning=True)
            else:
                self._report(f"mark {mark.mark_id}: D = {format_length(d)} saved "
                             f"({len(self.session)} marks)")
        elif change.action in ("move", "resize"):
            self._report(f"mark {mark.mark_id}: at x {format_length(mark.x_m)}, y "
                         f"{format_length(mark.y_m)}, D = {format_length(mark.diameter_m)} saved")
        elif change.action in ("confidence", "class"):
            self._report(f"mark {mark.mark_id}: class {mark.crater_class or '(none)'}, confidence "
                         f"{'(none)' if mark.confidence is None else f'{mark.confidence:.2f}'} saved")
        elif change.action == "delete":
            self._report(f"mark {mark.mark_id} deleted (undo with Ctrl-Z)")
        elif change.action == "select" and mark is not None:
            self._report(f"mark {mark.mark_id} selected: D = {format_length(mark.diameter_m)}")
        elif change.action == "area":
            self._report(f"counting area saved: {format_area(self.session.area_m2)}")

    def undo(self):
        """Undo the last change."""
        if self.session is not None and self.session.undo() is not None:
            self._refresh()
            self._panel_timer.start()

    def redo(self):
        """Redo the last undone change."""
        if self.session is not None and self.session.redo() is not None:
            self._refresh()
            self._panel_timer.start()

    def delete_selected(self):
        """Delete the selected mark."""
        return self._apply("delete_selected")

    def select(self, mark_id):
        """Select a mark (or none) and show its confidence and class in the controls."""
        change = self._apply("select", mark_id)
        if change.mark is not None:
            self._setting_controls = True
            try:
                conf = change.mark.confidence
                self.confidence_check.value = conf is not None
                if conf is not None:
                    self.confidence_spin.value = conf
                self.class_combo.value = change.mark.crater_class or ""
            finally:
                self._setting_controls = False
            self._sync_new_mark_settings()
        return change

    def centre_on(self, mark_id):
        """Select a mark and centre the view on it (the table's click)."""
        mark = self.session.mark(mark_id)
        self.select(mark_id)
        self._viewer.camera.center = (mark.y_m, mark.x_m)

    def set_confidence(self, confidence):
        """Confidence for new marks and the selected one (``None``: not recorded)."""
        self._setting_controls = True
        try:
            self.confidence_check.value = confidence is not None
            if confidence is not None:
                self.confidence_spin.value = confidence
        finally:
            self._setting_controls = False
        self._save_ui_state()
        return self._apply("set_confidence", confidence)

    def set_class(self, crater_class):
        """Class for new marks and the selected one (``None``: none)."""
        self._setting_controls = True
        try:
            self.class_combo.value = crater_class or ""
        finally:
            self._setting_controls = False
        self._save_ui_state()
        return self._apply("set_class", crater_class)

    def _on_confidence_changed(self):
        if getattr(self, "_setting_controls", False) or self.gestures is None:
            return
        self.set_confidence(self.confidence_spin.value if self.confidence_check.value else None)

    def _on_class_changed(self):
        if getattr(self, "_setting_controls", False) or self.gestures is None:
            return
        self.set_class(self.class_combo.value or None)

    def clear_area(self):
        """Make the whole surface the counting area."""
        if self.session is not None:
            self.session.set_area_polygon(None)
            self._after(Change("area"))

    # ------------------------------------------------------------ mouse
    def _world_to_xy(self, position):
        y, x = (float(v) for v in position[-2:])
        return x, y

    def _on_mouse_drag(self, layer, event):
        """napari drag callback on the marks layer: press, moves, release."""
        if (self.tool == "pan" or self._panning or self.gestures is None
                or getattr(event, "button", 1) not in (1, None)):
            return
        self._save_ui_state(save=False)          # the view goes to disk with the next change
        self._guard(self._apply, "press", *self._world_to_xy(event.position))
        yield
        while event.type == "mouse_move":
            self._guard(self._apply, "drag", *self._world_to_xy(event.position))
            yield
        self._guard(self._apply, "release", *self._world_to_xy(event.position))

    def _on_mouse_move(self, layer, event):
        """napari move callback: the guide ring, the rim preview and the cursor readout."""
        if self.gestures is not None:
            self.gestures.hover(*self._world_to_xy(event.position))
            self._refresh_guides()

    # ------------------------------------------------------------ exports
    def export(self, path):
        """Export to `path`: ``.diam`` or ``.scc`` for craterstats, anything else a counts CSV."""
        if self.session is None:
            raise UserError("export: start a session first")
        path = Path(path)
        writer = {".diam": export_diam, ".scc": export_scc}.get(path.suffix.lower(), export_counts)
        out = writer(self.session, path)
        self._report(f"exported to {out}")
        return out

    def _on_export(self, suffix):
        if self.session is None:
            raise UserError("export: start a session first")
        from qtpy.QtWidgets import QFileDialog

        default = str(self.session.directory / f"counts-{self.session.counter}"
                      f"{'-export.csv' if suffix == '.csv' else suffix}")
        path, _ = QFileDialog.getSaveFileName(self.native, f"Export {suffix}", default)
        if path:
            self.export(path)


def _set_style(label, style):
    """Set a label's style sheet only when it changes (Qt re-polishes on every call, ~5 ms)."""
    if label.native.styleSheet() != style:
        label.native.setStyleSheet(style)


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
