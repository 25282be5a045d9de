"""Qt parts of the dock: the sortable table of marks and the live SFD / R-plot panel.

Thin adapters (Qt and matplotlib): the rows come from :func:`mark_rows`, the curves from
:mod:`ctem.rplot` (``cumulative_sfd``, ``rplot_table``); nothing is computed here.
"""

from __future__ import annotations

import numpy as np
from qtpy.QtCore import QAbstractTableModel, QModelIndex, QSortFilterProxyModel, Qt
from qtpy.QtWidgets import QAbstractItemView, QTableView

from counting.units import format_length

#: Columns of the table: header, value of a mark (for sorting), text.
COLUMNS = (
    ("id", lambda m: m.mark_id, lambda m: str(m.mark_id)),
    ("D", lambda m: m.diameter_m, lambda m: format_length(m.diameter_m)),
    ("class", lambda m: m.crater_class or "", lambda m: m.crater_class or ""),
    ("conf.", lambda m: -1.0 if m.confidence is None else m.confidence,
     lambda m: "" if m.confidence is None else f"{m.confidence:.2f}"),
    ("x", lambda m: m.x_m, lambda m: format_length(m.x_m)),
    ("y", lambda m: m.y_m, lambda m: format_length(m.y_m)),
)


class _MarksModel(QAbstractTableModel):
    def __init__(self):
        super().__init__()
        self.marks = []
        self.rows = []
        self._cache = {}        # mark_id -> (mark, row): texts and sort keys per mark version

    def set_marks(self, marks):
        """Show `marks` (in mark_id order), telling the view only what changed.

        Rows are formatted once per mark version (a :class:`~counting.session.Mark` is
        frozen, so a changed mark is a new object). One mark more, one fewer or a few
        changed (what a gesture does) are an insert, a removal or a data change, which the
        sorting proxy places in O(log n) each; anything else resets the model.
        """
        marks = list(marks)
        old_ids = [m.mark_id for m in self.marks]
        new_ids = [m.mark_id for m in marks]
        new_rows = [self._row(m) for m in marks]
        if new_ids == old_ids:
            changed = [i for i, (a, b) in enumerate(zip(self.marks, marks)) if a is not b]
            self.marks, self.rows = marks, new_rows
            for i in changed:
                self.dataChanged.emit(self.index(i, 0), self.index(i, len(COLUMNS) - 1))
            return
        old_set, new_set = set(old_ids), set(new_ids)
        if len(old_ids) + 1 == len(new_ids) and old_set < new_set \
                and all(a is b for a, b in zip(self.marks, (m for m in marks if m.mark_id in old_set))):
            i = next(k for k, mark_id in enumerate(new_ids) if mark_id not in old_set)
            self.beginInsertRows(QModelIndex(), i, i)
            self.marks, self.rows = marks, new_rows
            self.endInsertRows()
            return
        if len(old_ids) == len(new_ids) + 1 and new_set < old_set \
                and all(a is b for a, b in zip((m for m in self.marks if m.mark_id in new_set), marks)):
            i = next(k for k, mark_id in enumerate(old_ids) if mark_id not in new_set)
            self.beginRemoveRows(QModelIndex(), i, i)
            self.marks, self.rows = marks, new_rows
            self.endRemoveRows()
            return
        self.beginResetModel()
        self.marks, self.rows = marks, new_rows
        self.endResetModel()

    def _row(self, mark):
        cached = self._cache.get(mark.mark_id)
        if cached is None or cached[0] is not mark:
            cached = (mark, tuple((text(mark), key(mark)) for _, key, text in COLUMNS))
            self._cache[mark.mark_id] = cached
        return cached[1]

    def rowCount(self, parent=QModelIndex()):  # noqa: N802 - Qt's name
        return 0 if parent.isValid() else len(self.marks)

    def columnCount(self, parent=QModelIndex()):  # noqa: N802 - Qt's name
        return len(COLUMNS)

    def data(self, index, role=Qt.ItemDataRole.DisplayRole):
        if not index.isValid():
            return None
        text, key = self.rows[index.row()][index.column()]
        if role == Qt.ItemDataRole.DisplayRole:
            return text
        if role == Qt.ItemDataRole.UserRole:
            return key
        return None

    def headerData(self, section, orientation, role=Qt.ItemDataRole.DisplayRole):  # noqa: N802
        if role == Qt.ItemDataRole.DisplayRole and orientation == Qt.Orientation.Horizontal:
            return COLUMNS[section][0]
        return None


class MarksTable:
    """A sortable table of the marks; a click calls ``on_pick(mark_id)``.

    Sorting uses each column's value (``UserRole``), not its text, so ``9.00 mm`` sorts
    below ``10.0 mm``.
    """

    def __init__(self, on_pick):
        self.model = _MarksModel()
        self.proxy = QSortFilterProxyModel()
        self.proxy.setSourceModel(self.model)
        self.proxy.setSortRole(Qt.ItemDataRole.UserRole)
        self.view = QTableView()
        self.view.setModel(self.proxy)
        self.view.setSortingEnabled(True)
        self.view.sortByColumn(0, Qt.SortOrder.DescendingOrder)
        self.view.setSelectionBehavior(QAbstractItemView.SelectionBehavior.SelectRows)
        self.view.setSelectionMode(QAbstractItemView.SelectionMode.SingleSelection)
        self.view.setEditTriggers(QAbstractItemView.EditTrigger.NoEditTriggers)
        self.view.verticalHeader().setVisible(False)
        self.view.horizontalHeader().setDefaultSectionSize(54)    # six columns in the dock
        self.view.horizontalHeader().setStretchLastSection(True)
        self.view.setMinimumHeight(140)
        self._on_pick = on_pick
        self.view.clicked.connect(self._clicked)

    def set_rows(self, marks):
        self.model.set_marks(marks)

    def mark_id_at(self, row):
        """The mark id shown in table row `row` (after sorting)."""
        return int(self.proxy.data(self.proxy.index(row, 0), Qt.ItemDataRole.UserRole))

    def click_row(self, row):
        """What a click on row `row` does (also used by the tests)."""
        self._on_pick(self.mark_id_at(row))

    def _clicked(self, index):
        self.click_row(index.row())


class SfdPanel:
    """The live cumulative SFD and R-plot of the marks (matplotlib in Qt).

    The axes, titles and the two curves are made once; a redraw moves the curves' data
    and rescales (no clearing, no new layout), and the canvas draws when Qt is idle. The
    same diameters on the same area (a change of selection, class or confidence) draw
    nothing: a draw of the two log axes takes 0.1-0.4 s on a loaded 2-core machine.
    """

    def __init__(self):
        from matplotlib.backends.backend_qtagg import FigureCanvasQTAgg
        from matplotlib.figure import Figure
        from matplotlib.ticker import NullFormatter

        self.figure = Figure(figsize=(3.4, 2.4), dpi=90)
        self.canvas = FigureCanvasQTAgg(self.figure)
        self.canvas.setMinimumHeight(170)
        self.ax_sfd, self.ax_r = self.figure.subplots(1, 2)
        self.ax_sfd.set_title("N(≥D) / A [m⁻²]", fontsize=7)
        self.ax_r.set_title("R", fontsize=7)
        (self.sfd_line,) = self.ax_sfd.plot([], [], ".", ms=3, color="tab:orange")
        (self.r_line,) = self.ax_r.plot([], [], "o-", ms=3, color="tab:blue")
        for ax in (self.ax_sfd, self.ax_r):
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.tick_params(labelsize=6)
            ax.xaxis.set_minor_formatter(NullFormatter())   # decades only: readable at 3 cm
            ax.yaxis.set_minor_formatter(NullFormatter())
            ax.set_xlabel("D [m]", fontsize=6)
            ax.set_xlim(1.0, 10.0, auto=True)   # log axes need positive limits before data
            ax.set_ylim(0.1, 1.0, auto=True)
        self.figure.tight_layout()
        self.num_drawn = None
        self._drawn_key = None

    def draw(self, diameters_m, area_m2):
        """Plot N(>=D)/A and R of `diameters_m` on `area_m2` (:mod:`ctem.rplot`)."""
        from ctem.rplot import cumulative_sfd, rplot_table

        d = np.asarray(diameters_m, dtype=float)
        key = (d.tobytes(), float(area_m2))
        if key == self._drawn_key:
            return                  # a selection, a class or a confidence: the same curves
        self._drawn_key = key
        if d.size:
            dd, n = cumulative_sfd(d, area_m2)
            table = rplot_table(d, area_m2)
            self.sfd_line.set_data(dd, n)
            self.r_line.set_data(table["diameter_mean_m"], table["r"])
            for ax in (self.ax_sfd, self.ax_r):
                ax.relim()
                ax.autoscale_view()
        else:
            self.sfd_line.set_data([], [])
            self.r_line.set_data([], [])
        self.canvas.draw_idle()
        self.num_drawn = int(d.size)
