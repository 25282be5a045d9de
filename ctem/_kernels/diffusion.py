"""Compiled variable-coefficient diffusion on a crater window (flux form).

Solves ``dz/dt = d/dx(K dz/dx) + d/dy(K dz/dy)`` (MRF15 Section 2.3.3) over a unit of
time with the explicit, second-order central-difference scheme of the v1.1
``util_diffusion_solver`` (ctem-as-coded 2.5):

    z_ij += dt / dx^2 * sum over the 4 neighbours nb of K_face (z_nb - z_ij),
    K_face = (K_ij + K_nb) / 2,

written as fluxes through the faces between window cells, each added to one cell and
subtracted from the other, so the volume is conserved to rounding. No flux crosses the
window border; a window that spans a whole grid axis is periodic along it. The number of
sub-steps is ``ceil(4 K_max dt_total / dx^2)`` (each sub-step ``dt <= dx^2 / (4 K_max)``,
the stability limit of the 5-point scheme). Twin: ``tests/reference/diffusion.py``.

Implementation (the same numbers, bit for bit, as accumulating every face flux in
row-major order of the face's first cell, east face before south face): each sub-step
*gathers* the four face fluxes of every cell in that same order and writes the new
height into a second buffer (the two halves of `work` alternate), so that the loop over
the inner cells of a row has no dependence between cells and no branch and vectorises
(:func:`_inner_span`; the window's border cells, where faces are missing or wrap, take
:func:`_cell_change`). On a closed window only the *active* cells are visited, those
whose own or a neighbour's diffusivity is not 0 (:func:`_active_runs`): the blanket
fills a disk and its rays leave gaps, so about half of the window never changes. Windows narrower than :data:`GATHER_MIN_WIDTH` keep
the scatter loop (:func:`_substeps_scatter`), cheaper there. The impact loop calls
:func:`diffuse_blanket`, which diffuses only the box of the window that the blanket reaches.
"""

import numpy as np

from ctem._kernels.stamp import WIN_COL0, WIN_HEIGHT, WIN_ROW0, WIN_WIDTH, copy_window_in, window_fields, wrap
from ctem._numba import jit


@jit
def _face_flux(c, kappa_a, kappa_b, z_a, z_b):
    """Flux from cell b into cell a through their face, ``c K_face (z_b - z_a)`` [m].

    ``K_face`` is the mean of the two diffusivities; the flux is 0 when it is 0.
    """
    k_face = 0.5 * (kappa_a + kappa_b)
    return c * k_face * (z_b - z_a) if k_face != 0.0 else 0.0


@jit
def _cell_change(z, kappa, i, j, height, width, periodic_rows, periodic_cols, c):
    """Change of cell ``(i, j)`` in one sub-step, summed in the order of the row-major scatter.

    The fluxes through the faces of the cell are ordered by the face's first cell (the
    north face belongs to the cell above, the west face to the cell on the left; across a
    periodic border these come after the cell's own east and south faces).
    """
    zij = z[i, j]
    kij = kappa[i, j]
    has_up = i > 0 or (periodic_rows and height > 1)
    has_left = j > 0 or (periodic_cols and width > 1)
    iu = i - 1 if i > 0 else height - 1
    jl = j - 1 if j > 0 else width - 1
    q_up = _face_flux(c, kappa[iu, j], kij, z[iu, j], zij) if has_up else 0.0
    q_left = _face_flux(c, kappa[i, jl], kij, z[i, jl], zij) if has_left else 0.0
    q_east = 0.0
    if j + 1 < width or (periodic_cols and width > 1):
        jr = j + 1 if j + 1 < width else 0
        q_east = _face_flux(c, kij, kappa[i, jr], zij, z[i, jr])
    q_south = 0.0
    if i + 1 < height or (periodic_rows and height > 1):
        i_d = i + 1 if i + 1 < height else 0
        q_south = _face_flux(c, kij, kappa[i_d, j], zij, z[i_d, j])
    acc = 0.0
    if i > 0:
        acc -= q_up
    if j > 0:
        acc -= q_left
    acc += q_east
    acc += q_south
    if j == 0:
        acc -= q_left
    if i == 0:
        acc -= q_up
    return acc


@jit
def _inner_span(z, kappa, z_next, i, lo, hi, c):
    """``z_next[i, j]`` = the new height of the cells ``lo <= j <= hi`` of row ``i``, all four of
    whose faces exist (``0 < i < height - 1``, ``1 <= lo``, ``hi <= width - 2``).

    The order is the plain one; no branch, unsigned indices: vectorised.
    """
    for t in range(hi - lo + 1):
        j = np.uint64(lo + t)
        jl = np.uint64(lo + t - 1)
        jr = np.uint64(lo + t + 1)
        zij = z[i, j]
        kij = kappa[i, j]
        q_up = _face_flux(c, kappa[i - 1, j], kij, z[i - 1, j], zij)
        q_left = _face_flux(c, kappa[i, jl], kij, z[i, jl], zij)
        q_east = _face_flux(c, kij, kappa[i, jr], zij, z[i, jr])
        q_south = _face_flux(c, kij, kappa[i + 1, j], zij, z[i + 1, j])
        z_next[i, j] = zij + ((((0.0 - q_up) - q_left) + q_east) + q_south)


@jit
def _active(kappa, i, j, height, width):
    """Whether a cell of a closed window can change: its own or a neighbour's diffusivity is not 0."""
    return (kappa[i, j] != 0.0 or (i > 0 and kappa[i - 1, j] != 0.0) or (i + 1 < height and kappa[i + 1, j] != 0.0)
            or (j > 0 and kappa[i, j - 1] != 0.0) or (j + 1 < width and kappa[i, j + 1] != 0.0))


@jit
def _active_runs(kappa, height, width):
    """The runs ``(row, first, last)`` of the active cells (:func:`_active`) of a closed window, row-major.

    Every face of a cell outside them has ``K_face = 0``, so it never changes: a sub-step
    needs only the runs (the corners of the window beyond the blanket, the gaps between
    the rays).
    """
    num_runs = 0
    for i in range(height):
        inside = False
        for j in range(width):
            active = _active(kappa, i, j, height, width)
            num_runs += active and not inside
            inside = active
    runs = np.empty((num_runs, 3), np.int64)
    k = 0
    for i in range(height):
        inside = False
        for j in range(width):
            active = _active(kappa, i, j, height, width)
            if active and not inside:
                runs[k, 0] = i
                runs[k, 1] = j
            if inside and not active:
                runs[k, 2] = j - 1
                k += 1
            inside = active
        if inside:
            runs[k, 2] = width - 1
            k += 1
    return runs


#: Cell sub-steps (window cells x sub-steps) from which a closed window is first cut into active runs.
ACTIVE_RUNS_MIN_WORK = 200000


@jit
def _substeps_runs(z, z_next, kappa, height, width, num_substeps):
    """The sub-steps of a closed window on its active runs only (:func:`_active_runs`), gathering
    per cell into the other buffer; returns the buffer holding the result.

    Same numbers, bit for bit, as every cell of every row: a cell outside the runs
    would get a change of exactly 0. Both buffers start as copies of the
    window, so the cells outside the runs hold their heights in either.
    """
    c = 1.0 / num_substeps
    runs = _active_runs(kappa, height, width)
    for i in range(height):
        for j in range(width):
            z_next[i, j] = z[i, j]
    for _ in range(num_substeps):
        for r in range(runs.shape[0]):
            i = runs[r, 0]
            a = runs[r, 1]
            b = runs[r, 2]
            if 0 < i < height - 1:
                lo = max(a, 1)
                hi = min(b, width - 2)
                if a == 0:
                    z_next[i, 0] = z[i, 0] + _cell_change(z, kappa, i, 0, height, width, False, False, c)
                if lo <= hi:
                    _inner_span(z, kappa, z_next, i, lo, hi, c)
                if b == width - 1 and width > 1:
                    z_next[i, b] = z[i, b] + _cell_change(z, kappa, i, b, height, width, False, False, c)
            else:
                for j in range(a, b + 1):
                    z_next[i, j] = z[i, j] + _cell_change(z, kappa, i, j, height, width, False, False, c)
        z, z_next = z_next, z
    return z


@jit
def _closed_row(z, kappa, z_next, i, height, width, c):
    """``z_next[i, :width]`` = the new heights of row ``i`` of a closed window (no face leaves it).

    Missing faces (above the first row, below the last, left of column 0, right of the
    last column) carry no flux; the inner columns take a vectorised loop.
    """
    up = i > 0
    down = i + 1 < height
    iu = i - 1 if up else i
    i_d = i + 1 if down else i
    for j in range(1, width - 1):
        zij = z[i, j]
        kij = kappa[i, j]
        q_up = _face_flux(c, kappa[iu, j], kij, z[iu, j], zij) if up else 0.0
        q_left = _face_flux(c, kappa[i, j - 1], kij, z[i, j - 1], zij)
        q_east = _face_flux(c, kij, kappa[i, j + 1], zij, z[i, j + 1])
        q_south = _face_flux(c, kij, kappa[i_d, j], zij, z[i_d, j]) if down else 0.0
        z_next[i, j] = zij + ((((0.0 - q_up) - q_left) + q_east) + q_south)
    for j in (0, width - 1):
        zij = z[i, j]
        kij = kappa[i, j]
        q_up = _face_flux(c, kappa[iu, j], kij, z[iu, j], zij) if up else 0.0
        q_left = _face_flux(c, kappa[i, j - 1], kij, z[i, j - 1], zij) if j > 0 else 0.0
        q_east = _face_flux(c, kij, kappa[i, j + 1], zij, z[i, j + 1]) if j + 1 < width else 0.0
        q_south = _face_flux(c, kij, kappa[i_d, j], zij, z[i_d, j]) if down else 0.0
        z_next[i, j] = zij + ((((0.0 - q_up) - q_left) + q_east) + q_south)
        if width == 1:
            break


@jit(inline="always")
def _next_index(k, size, periodic):
    """Index after ``k`` along a window axis of `size` cells: 0 past the end when periodic, else -1."""
    if k + 1 < size:
        return k + 1
    return 0 if periodic else -1


@jit(inline="always")
def _scatter_face(z, dz, kappa, i, j, a, b, c):
    """Scatter the flux through the face between cells ``(i, j)`` and ``(a, b)`` into `dz` (none when ``K_face = 0``)."""
    k_face = 0.5 * (kappa[i, j] + kappa[a, b])
    if k_face != 0.0:
        q = c * k_face * (z[a, b] - z[i, j])
        dz[i, j] += q
        dz[a, b] -= q


@jit
def _substeps_scatter(z, dz, kappa_window_px2, height, width, periodic_rows, periodic_cols, num_substeps):
    """The sub-steps as a row-major scatter of face fluxes (cheaper on narrow windows; same result)."""
    c = 1.0 / num_substeps
    for _ in range(num_substeps):
        dz[:height, :width] = 0.0
        for i in range(height):
            for j in range(width):
                jn = _next_index(j, width, periodic_cols)
                if jn >= 0:  # east face (i, j) - (i, j + 1)
                    _scatter_face(z, dz, kappa_window_px2, i, j, i, jn, c)
                i_n = _next_index(i, height, periodic_rows)
                if i_n >= 0:  # south face (i, j) - (i + 1, j)
                    _scatter_face(z, dz, kappa_window_px2, i, j, i_n, j, c)
        for i in range(height):
            for j in range(width):
                z[i, j] += dz[i, j]


@jit
def _substeps_gather(z, z_next, kappa, height, width, periodic_rows, periodic_cols, num_substeps):
    """The sub-steps gathering per cell into the other buffer; returns the buffer holding the result.

    A closed window with at least :data:`ACTIVE_RUNS_MIN_WORK` cell sub-steps goes by its
    active runs (:func:`_substeps_runs`), a smaller one row by row (:func:`_closed_row`); a
    periodic one row by row, the border cells (where the wrap changes the order) by
    :func:`_cell_change`.
    """
    closed = not (periodic_rows or periodic_cols)
    if closed and height * width * num_substeps >= ACTIVE_RUNS_MIN_WORK:
        return _substeps_runs(z, z_next, kappa, height, width, num_substeps)
    c = 1.0 / num_substeps
    for _ in range(num_substeps):
        for i in range(height):
            if closed:  # little work: finding the active runs would cost more than it saves
                _closed_row(z, kappa, z_next, i, height, width, c)
            elif 0 < i < height - 1 and width > 2:
                _inner_span(z, kappa, z_next, i, 1, width - 2, c)
                z_next[i, 0] = z[i, 0] + _cell_change(z, kappa, i, 0, height, width, periodic_rows,
                                                      periodic_cols, c)
                z_next[i, width - 1] = z[i, width - 1] + _cell_change(z, kappa, i, width - 1, height, width,
                                                                      periodic_rows, periodic_cols, c)
            else:
                for j in range(width):
                    z_next[i, j] = z[i, j] + _cell_change(z, kappa, i, j, height, width, periodic_rows,
                                                          periodic_cols, c)
        z, z_next = z_next, z
    return z


#: Window width from which the sub-steps gather per cell (vectorised) rather than scatter.
GATHER_MIN_WIDTH = 20


@jit
def diffuse_window(elevation_m, spec, kappa_window_px2, work):
    """Diffuse the elevation inside a window for one time unit; modifies `elevation_m` in place.

    Parameters
    ----------
    elevation_m : ndarray (n, n) float64
        Elevation [m], modified in place inside the window.
    spec : ndarray (WIN_SIZE,) int64
        The window (:func:`ctem._kernels.stamp.window_spec`).
    kappa_window_px2 : ndarray (>= height, >= width) float64
        Diffusivity times the duration over the pixel area, ``K t / dx^2``
        [dimensionless], per window cell; not modified.
    work : ndarray (2, >= height, >= width) float64
        Scratch.

    Returns
    -------
    num_substeps : int
        Explicit sub-steps taken (0 when K is zero everywhere).
    """
    n, row0, col0, height, width = window_fields(spec)
    periodic_rows = height == n
    periodic_cols = width == n
    kappa = kappa_window_px2
    kappa_max = 0.0
    for i in range(height):
        for j in range(width):
            kappa_max = max(kappa_max, kappa[i, j])
    if kappa_max <= 0.0:
        return 0
    # kappa is K t / dx^2: the scheme is written in pixel units over a unit duration.
    num_substeps = int(np.ceil(4.0 * kappa_max))
    z = work[0]
    z_next = work[1]
    copy_window_in(z, elevation_m, row0, col0, height, width, n)
    split = min(width, n - col0)  # the write-back below uses the same two column runs
    if width < GATHER_MIN_WIDTH:
        _substeps_scatter(z, z_next, kappa, height, width, periodic_rows, periodic_cols, num_substeps)
    else:
        z = _substeps_gather(z, z_next, kappa, height, width, periodic_rows, periodic_cols, num_substeps)
    for i in range(height):
        row = wrap(row0 + i, n)
        for j in range(split):
            elevation_m[row, col0 + j] = z[i, j]
        for j in range(split, width):
            elevation_m[row, col0 + j - n] = z[i, j]
    return num_substeps


@jit
def _axis_box(lo, hi, size, n):
    """The window rows (or columns) ``[lo, hi]`` that hold a non-zero thickness, widened by the
    one cell on each side that their faces reach, within ``[0, size)``; the whole axis
    when the window is periodic along it (``size == n``: the faces wrap)."""
    if size == n:
        return 0, size - 1
    return max(lo - 1, 0), min(hi + 1, size - 1)


@jit
def diffuse_blanket(elevation_m, spec, thickness_m, soften, pixel_size_m, kappa, work):
    """Ejecta-blanketing diffusion under one crater's blanket (MRF15 Section 2.3.3): diffuse
    the elevation for one time unit with ``K = soften * b_e * dx`` [m^2 per time unit],
    ``b_e`` the blanket's thickness (`thickness_m` on the window `spec`, ``dx`` the pixel
    side [m]), in place; returns the sub-steps taken (:func:`diffuse_window`).

    Only the box of the cells with ``b_e != 0``, widened by one cell, is diffused: every
    face outside it has ``K_face = 0``, so its cells keep their height and the cells
    inside get the numbers of the whole window, bit for bit (a missing face and a face
    of zero diffusivity both add ``+0.0``; the one difference: a cell outside the box that
    holds ``-0.0`` keeps its sign, where the whole window's ``z + 0.0`` gives ``+0.0``, the
    same number). The blanket of a crater of a pixel or less fills half its window (rays,
    the cavity). `spec` is restored on return; `kappa` (>= the box) is scratch.
    """
    n, row0, col0, height, width = window_fields(spec)
    a_lo = height
    a_hi = -1
    b_lo = width
    b_hi = -1
    for a in range(height):
        for b in range(width):
            if thickness_m[a, b] != 0.0:
                a_lo = min(a_lo, a)
                a_hi = max(a_hi, a)
                b_lo = min(b_lo, b)
                b_hi = max(b_hi, b)
    if a_hi < 0:
        return 0
    a_lo, a_hi = _axis_box(a_lo, a_hi, height, n)
    b_lo, b_hi = _axis_box(b_lo, b_hi, width, n)
    box_h = a_hi - a_lo + 1
    box_w = b_hi - b_lo + 1
    for a in range(box_h):
        for b in range(box_w):
            kappa[a, b] = soften * thickness_m[a_lo + a, b_lo + b] / pixel_size_m  # K t / dx^2, t = 1
    spec[WIN_ROW0] = wrap(row0 + a_lo, n)
    spec[WIN_COL0] = wrap(col0 + b_lo, n)
    spec[WIN_HEIGHT] = box_h
    spec[WIN_WIDTH] = box_w
    num_substeps = diffuse_window(elevation_m, spec, kappa, work)
    spec[WIN_ROW0] = row0
    spec[WIN_COL0] = col0
    spec[WIN_HEIGHT] = height
    spec[WIN_WIDTH] = width
    return num_substeps
