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

    def set_marks(self, marks):
        # Texts and sort keys once per refill: the view and the sorting ask many times.
        self.beginResetModel()
        self.marks = list(marks)
        self.rows = [tuple((text(m), key(m)) for _, key, text in COLUMNS) for m in self.marks]
        self.endResetModel()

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
        self.view.setMinimumHeight(160)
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
    """The live cumulative SFD and R-plot of the marks (matplotlib in Qt)."""

    def __init__(self):
        from matplotlib.backends.backend_qtagg import FigureCanvasQTAgg
        from matplotlib.figure import Figure

        self.figure = Figure(figsize=(3.4, 2.4), dpi=90)
        self.canvas = FigureCanvasQTAgg(self.figure)
        self.canvas.setMinimumHeight(200)
        self.ax_sfd, self.ax_r = self.figure.subplots(1, 2)
        self.num_drawn = None

    def draw(self, diameters_m, area_m2):
        """Plot N(>=D)/A and R of `diameters_m` on `area_m2` (:mod:`ctem.rplot`)."""
        from ctem.rplot import cumulative_sfd, rplot_table

        d = np.asarray(diameters_m, dtype=float)
        for ax in (self.ax_sfd, self.ax_r):
            ax.clear()
            ax.tick_params(labelsize=6)
        self.ax_sfd.set_title("N(≥D) / A [m⁻²]", fontsize=7)
        self.ax_r.set_title("R", fontsize=7)
        if d.size:
            dd, n = cumulative_sfd(d, area_m2)
            self.ax_sfd.loglog(dd, n, ".", ms=3, color="tab:orange")
            table = rplot_table(d, area_m2)
            self.ax_r.loglog(table["diameter_mean_m"], table["r"], "o-", ms=3, color="tab:blue")
        for ax in (self.ax_sfd, self.ax_r):
            ax.set_xlabel("D [m]", fontsize=6)
        self.figure.tight_layout()
        self.canvas.draw_idle()
        self.num_drawn = int(d.size)
