"""What a counter's mouse and keys do to the marks: the gesture logic, without Qt.

Pure Python. :class:`Gestures` turns presses, drags, releases, hovers and keyboard
edits into :class:`counting.session.CountingSession` calls, and keeps the state of the
gesture in progress (rim clicks so far, the preview circle, the counting-area vertices,
the selection). The widget only translates viewer events into these calls and draws
:attr:`Gestures.preview`, :attr:`Gestures.rim_points_m` and the selection. Positions
are ``(x_m, y_m)`` [m], x first.

Tools
-----
``rim``
    Three clicks on the rim; after two, :attr:`preview` follows the cursor with the
    circle through the two clicks and the cursor.
``drag``
    Press on the centre, release on the rim; :attr:`preview` follows the drag.
``edit``
    Press on a mark to select it; drag its inside to move it, its rim to resize it.
``area``
    Clicks add vertices of the counting area; :meth:`close_area` closes it.
``pan``
    Nothing: the viewer pans.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from counting.geometry import CollinearPointsError, circle_from_centre_and_rim, circle_through_three_points
from ctem.errors import UserError

#: Tools: value -> label shown in the tool menu (with its key).
TOOLS = {
    "rim": "three clicks on the rim (R)",
    "drag": "drag centre to rim (D)",
    "edit": "select, move, resize (E)",
    "area": "counting area: click vertices, Enter closes (A)",
    "pan": "pan / zoom (Z)",
}

#: The rim of a mark, for the edit tool, is within this fraction of its radius (or the
#: grab tolerance, whichever is larger).
RIM_GRAB_FRACTION = 0.2

#: A drag shorter than this many pixels is a click, not a crater.
MIN_DRAG_PX = 1.0


@dataclass(frozen=True)
class Change:
    """What a gesture did: ``action`` is ``add``, ``move``, ``resize``, ``select``,
    ``area`` or ``None`` (nothing saved); ``mark`` the mark concerned, if any."""

    action: str | None
    mark: object = None


NOTHING = Change(None)


class Gestures:
    """The gesture in progress and the selection, for one session.

    Parameters
    ----------
    session : CountingSession
        Where every change goes.
    grab_tolerance_m : float
        How far outside a mark's circle a press still picks it [m] (the widget sets it
        from the zoom: a few screen pixels).
    """

    def __init__(self, session, *, grab_tolerance_m=0.0):
        self.session = session
        self.grab_tolerance_m = float(grab_tolerance_m)
        self.tool = "rim"
        self.selected_id = None
        self.new_confidence = None
        """Confidence given to new marks (``None``: not recorded)."""
        self.new_class = None
        """Class given to new marks (``None``: none)."""
        self.rim_points_m: list[tuple[float, float]] = []
        self.area_vertices_m: list[tuple[float, float]] = []
        self.preview = None
        """``(x_m, y_m, diameter_m)`` of the circle being drawn, or ``None``."""
        self.cursor_m = None
        self._drag_start = None
        self._edit = None

    @property
    def pixel_size_m(self):
        return self.session.surface.pixel_size_m

    # ------------------------------------------------------------ tool and selection
    def set_tool(self, tool):
        """Switch tool (one of :data:`TOOLS`), dropping the gesture in progress."""
        if tool not in TOOLS:
            raise UserError(f"tool: must be one of {', '.join(TOOLS)} (got {tool!r})")
        self.tool = tool
        self.cancel()

    def cancel(self):
        """Drop the gesture in progress (rim clicks, drag, edit, area vertices)."""
        self.rim_points_m.clear()
        self.area_vertices_m.clear()
        self.preview = None
        self._drag_start = None
        self._edit = None

    def select(self, mark_id):
        """Select a mark (or, with ``None``, none)."""
        if mark_id is not None and mark_id not in self.session:
            mark_id = None
        self.selected_id = mark_id
        return Change("select", None if mark_id is None else self.session.mark(mark_id))

    def forget_missing_selection(self):
        """Deselect a mark that no longer exists (after undo, redo or delete)."""
        if self.selected_id is not None and self.selected_id not in self.session:
            self.selected_id = None

    # ------------------------------------------------------------ mouse
    def press(self, x_m, y_m) -> Change:
        """Mouse press at ``(x_m, y_m)``."""
        x, y = float(x_m), float(y_m)
        self.cursor_m = (x, y)
        self.session.touch()
        if self.tool == "rim":
            self.rim_points_m.append((x, y))
            if len(self.rim_points_m) < 3:
                self._update_rim_preview()
                return NOTHING
            pts = list(self.rim_points_m)
            self.rim_points_m.clear()
            self.preview = None
            cx, cy, d = circle_through_three_points(*pts)
            return self._add(cx, cy, d)
        if self.tool == "drag":
            self._drag_start = (x, y)
            self.preview = (x, y, 0.0)
        elif self.tool == "edit":
            mark_id = self.session.find_mark(x, y, tolerance_m=self.grab_tolerance_m)
            self._edit = None
            change = self.select(mark_id)
            if mark_id is not None:
                m = self.session.mark(mark_id)
                radius_m = m.diameter_m / 2.0
                dist_m = self.session.distance_m(x, y, m.x_m, m.y_m)
                on_rim = abs(dist_m - radius_m) <= max(RIM_GRAB_FRACTION * radius_m,
                                                       self.grab_tolerance_m)
                self._edit = ("resize" if on_rim else "move", mark_id, x - m.x_m, y - m.y_m)
            return change
        elif self.tool == "area":
            self.area_vertices_m.append(self._on_surface(x, y))
        return NOTHING

    def drag(self, x_m, y_m) -> Change:
        """Mouse move with the button held, at ``(x_m, y_m)``: updates the preview only."""
        x, y = float(x_m), float(y_m)
        self.cursor_m = (x, y)
        if self.tool == "drag" and self._drag_start is not None:
            self.preview = circle_from_centre_and_rim(self._drag_start, (x, y))
        elif self.tool == "edit" and self._edit is not None:
            kind, mark_id, dx, dy = self._edit
            m = self.session.mark(mark_id)
            if kind == "move":
                self.preview = (x - dx, y - dy, m.diameter_m)
            else:
                self.preview = (m.x_m, m.y_m, 2.0 * self.session.distance_m(x, y, m.x_m, m.y_m))
        return NOTHING

    def hover(self, x_m, y_m) -> None:
        """Mouse move without a button, at ``(x_m, y_m)``: the rim preview follows it."""
        self.cursor_m = (float(x_m), float(y_m))
        if self.tool == "rim":
            self._update_rim_preview()

    def release(self, x_m, y_m) -> Change:
        """Mouse release at ``(x_m, y_m)``: completes drags and edits."""
        x, y = float(x_m), float(y_m)
        try:
            if self.tool == "drag" and self._drag_start is not None:
                cx, cy, d = circle_from_centre_and_rim(self._drag_start, (x, y))
                self._drag_start = None
                if d < MIN_DRAG_PX * self.pixel_size_m:    # a click, not a drag
                    return NOTHING
                return self._add(cx, cy, d)
            if self.tool == "edit" and self._edit is not None:
                kind, mark_id, dx, dy = self._edit
                self._edit = None
                m = self.session.mark(mark_id)
                if kind == "move":
                    if (x - dx, y - dy) != (m.x_m, m.y_m):
                        return Change("move", self.session.move(mark_id, x - dx, y - dy))
                else:
                    d = 2.0 * self.session.distance_m(x, y, m.x_m, m.y_m)
                    if d != m.diameter_m:
                        return Change("resize", self.session.resize(mark_id, d))
            return NOTHING
        finally:
            if self.tool != "rim":
                self.preview = None

    # ------------------------------------------------------------ keyboard edits
    def step_selection(self, step) -> Change:
        """Select the next (``step=+1``) or previous (``-1``) mark in id order."""
        return self.select(self.session.neighbour(self.selected_id, step))

    def nudge(self, dx_px, dy_px) -> Change:
        """Move the selected mark by ``(dx_px, dy_px)`` pixels of the DEM."""
        if self.selected_id is None:
            return NOTHING
        m = self.session.mark(self.selected_id)
        h = self.pixel_size_m
        return Change("move", self.session.move(m.mark_id, m.x_m + dx_px * h, m.y_m + dy_px * h))

    def grow(self, factor) -> Change:
        """Multiply the selected mark's diameter by `factor` (> 0)."""
        if self.selected_id is None:
            return NOTHING
        if not factor > 0:
            raise UserError(f"factor: must be > 0 (got {factor!r})")
        m = self.session.mark(self.selected_id)
        return Change("resize", self.session.resize(m.mark_id, m.diameter_m * factor))

    def set_confidence(self, confidence) -> Change:
        """Set the confidence of new marks, and of the selected mark if there is one."""
        self.new_confidence = confidence
        if self.selected_id is None:
            return NOTHING
        return Change("confidence", self.session.set_confidence(self.selected_id, confidence))

    def set_class(self, crater_class) -> Change:
        """Set the class of new marks, and of the selected mark if there is one."""
        self.new_class = crater_class or None
        if self.selected_id is None:
            return NOTHING
        return Change("class", self.session.set_class(self.selected_id, self.new_class))

    def delete_selected(self) -> Change:
        """Delete the selected mark."""
        if self.selected_id is None:
            return NOTHING
        mark = self.session.delete(self.selected_id)
        self.selected_id = None
        return Change("delete", mark)

    def close_area(self) -> Change:
        """Make the clicked vertices the counting area (3 or more)."""
        vertices = list(self.area_vertices_m)
        if len(vertices) < 3:
            raise UserError(f"counting area: click at least 3 vertices before closing it "
                            f"(got {len(vertices)}); Escape drops them")
        self.session.set_area_polygon(vertices)
        self.area_vertices_m.clear()
        return Change("area")

    # ------------------------------------------------------------ internals
    def _add(self, cx, cy, d) -> Change:
        mark = self.session.add(cx, cy, d, confidence=self.new_confidence,
                                crater_class=self.new_class)
        self.selected_id = mark.mark_id     # the newest mark takes the class/confidence keys
        return Change("add", mark)

    def _update_rim_preview(self):
        self.preview = None
        if len(self.rim_points_m) == 2 and self.cursor_m is not None:
            try:
                self.preview = circle_through_three_points(*self.rim_points_m, self.cursor_m)
            except CollinearPointsError:
                self.preview = None

    def _on_surface(self, x, y):
        """Clamp a vertex onto the surface (the area polygon must lie on it)."""
        s = self.session.surface
        half = s.pixel_size_m / 2.0
        width_m, height_m = s.side_m
        return (min(max(x, -half), width_m - half), min(max(y, -half), height_m - half))


def preview_size_text(preview) -> str:
    """The size readout while marking, e.g. ``D = 12.5 mm``; ``""`` without a preview."""
    from counting.units import format_length

    if preview is None or not preview[2] > 0:
        return ""
    return f"D = {format_length(preview[2])}"


#: Fewest screen pixels the smallest countable crater should cover; below it the
#: counter is warned to zoom in. Robbins et al. (2014, Icarus 234, 109-131) found that
#: counters, experts and volunteers alike, stop agreeing on craters smaller than about
#: 7-10 pixels across; a crater shown on fewer screen pixels than that is as hard to see.
MIN_SCREEN_PX_SMALLEST = 8.0


def zoom_warning(smallest_diameter_m, screen_px_per_m) -> str:
    """A warning when the smallest countable crater covers fewer than
    :data:`MIN_SCREEN_PX_SMALLEST` screen pixels at this zoom; ``""`` otherwise."""
    from counting.units import format_length

    covered_px = float(smallest_diameter_m) * float(screen_px_per_m)
    if not math.isfinite(covered_px) or covered_px >= MIN_SCREEN_PX_SMALLEST:
        return ""
    return (f"zoom in: the smallest countable crater ({format_length(smallest_diameter_m)}) "
            f"covers only {covered_px:.1f} screen px here (at least {MIN_SCREEN_PX_SMALLEST:g} needed "
            "to see it)")


__all__ = ["TOOLS", "RIM_GRAB_FRACTION", "MIN_DRAG_PX", "MIN_SCREEN_PX_SMALLEST", "Change",
           "Gestures", "preview_size_text", "zoom_warning"]
