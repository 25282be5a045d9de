"""Per-pixel crater tag layers and cookie cutting (paper Section 2.3.1).

Every crater tags the pixels of its footprint (the paper's ``1.05 D_c`` circle; see
:mod:`ctem._kernels.tags` for the discrete disk) with its integer id, marks each pixel
rim or bowl, and stores per pixel the pre-impact reference plane (raised later by the
rims of newer craters) and the depth below its mean rim just after formation. These are
what :mod:`ctem.tally` measures to decide whether a crater is still countable.

A pixel holds at most ``num_layers`` tags. When a new crater tags a pixel it first
erases (cookie-cuts) the tags of craters smaller than ``cookie_cut_ratio`` times its own
diameter; a large crater covered by small ones keeps its tags. When a pixel's layers are
still all full, the tag of the smallest crater there (possibly the new one) is dropped
and counted in :attr:`TagLayers.num_dropped`. With ``cookie_cut_ratio >= 1`` every stored
tag is at least as large as the new crater, so the new crater's own tag is the one
dropped: a pixel that already records ``num_layers`` nested larger craters does not
record a smaller one. The v1.1 comment suggests 1-2 layers per order of magnitude of
resolution; 10 (the v1.1 examples) covers a 2000-px grid.

Crater ids are integers from 1 (0 is an empty slot); the paper used the diameter as the
id, which this toolkit does not.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ctem._kernels import tags as _kernel
from ctem.errors import UserError

#: Tag layers per pixel (v1.1 ``NUMLAYERS`` in every example; ctem-as-coded 1.4).
DEFAULT_NUM_LAYERS = 10
#: Paper default: a new crater erases the tags of craters smaller than itself
#: (Section 2.3.1). The v1.1 code used ``COOKIESIZE = 3.0``.
PAPER_COOKIE_CUT_RATIO = 1.0
#: Bytes per (pixel, layer) slot: int32 id + uint8 rim flag + 2 float32.
SLOT_NBYTES = 4 + 1 + 4 + 4
#: Bytes per crater id held here (diameter float64 + erased flag).
CRATER_NBYTES = 8 + 1
#: Extra bytes per stored tag while a tally runs (one int64 slot index).
TALLY_NBYTES_PER_TAG = 8


@dataclass(eq=False, kw_only=True)
class TagLayers:
    """The tag arrays shared with the compiled impact loop, plus per-crater attributes.

    Attributes
    ----------
    tag_id : (n, n, L) int32 ndarray
        Crater id per layer; 0 = empty slot.
    tag_is_rim : (n, n, L) uint8 ndarray
        1 rim pixel, 0 bowl pixel.
    tag_baseline_m : (n, n, L) float32 ndarray
        Pre-impact reference plane at the pixel [m], raised by later rims.
    tag_original_depth_m : (n, n, L) float32 ndarray
        Depth below the crater's mean rim just after formation [m].
    crater_diameter_m : (num_ids,) float64 ndarray
        Final diameter of each crater by id [m]; 0 for ids not yet formed (index 0 unused).
    erased : (num_ids,) bool ndarray
        True once a crater has lost all its tags (cookie cutting, dropped layers) or was
        erased by a tally.
    num_cut : int
        Tags erased by cookie cutting so far.
    num_dropped : int
        Tags lost because a pixel's layers were full (see the module docstring).
    """

    tag_id: np.ndarray
    tag_is_rim: np.ndarray
    tag_baseline_m: np.ndarray
    tag_original_depth_m: np.ndarray
    crater_diameter_m: np.ndarray
    erased: np.ndarray
    num_cut: int = 0
    num_dropped: int = 0

    @classmethod
    def empty(cls, grid_size: int, *, num_layers: int = DEFAULT_NUM_LAYERS,
              max_num_craters: int = 0) -> "TagLayers":
        """Empty layers for an ``n x n`` grid, with room for ids ``1..max_num_craters``.

        Examples
        --------
        >>> layers = TagLayers.empty(8, num_layers=3, max_num_craters=5)
        >>> layers.tag_id.shape, layers.num_layers, layers.max_num_craters
        ((8, 8, 3), 3, 5)
        """
        if not (isinstance(grid_size, (int, np.integer)) and grid_size >= 1):
            raise UserError(f"surface.grid_size: must be an integer >= 1 (got {grid_size!r})")
        if not (isinstance(num_layers, (int, np.integer)) and 1 <= num_layers <= 255):
            raise UserError(f"num_layers: must be an integer in [1, 255] (got {num_layers!r})")
        if max_num_craters < 0:
            raise UserError(f"max_num_craters: must be >= 0 (got {max_num_craters!r})")
        shape = (int(grid_size), int(grid_size), int(num_layers))
        # np.full, not np.zeros: the layers' memory is written here, in the run's set-up, as
        # Surface.flat writes its grids, not page by page at first touch inside the compiled
        # impact loop (np.zeros maps untouched pages). On the 2-core virtual machine of
        # docs/performance.md a first touch cost 1.5-10 us a 4 KiB page; the peer list's 200
        # craters (1000^2, 10 layers, 130 MB of tags) took 0.54 ms a crater in the loop with
        # the layers untouched and 0.40 ms with them written first, 7 % more for the whole run.
        return cls(
            tag_id=np.full(shape, 0, dtype=np.int32),
            tag_is_rim=np.full(shape, 0, dtype=np.uint8),
            tag_baseline_m=np.full(shape, 0, dtype=np.float32),
            tag_original_depth_m=np.full(shape, 0, dtype=np.float32),
            crater_diameter_m=np.zeros(int(max_num_craters) + 1, dtype=np.float64),
            erased=np.zeros(int(max_num_craters) + 1, dtype=bool),
        )

    @property
    def grid_size(self) -> int:
        """Pixels per side ``n``."""
        return self.tag_id.shape[0]

    @property
    def num_layers(self) -> int:
        """Tag layers per pixel ``L``."""
        return self.tag_id.shape[2]

    @property
    def max_num_craters(self) -> int:
        """Largest crater id the per-crater arrays hold now."""
        return self.crater_diameter_m.shape[0] - 1

    @property
    def nbytes(self) -> int:
        """Memory held by the arrays [bytes]."""
        return sum(a.nbytes for a in (self.tag_id, self.tag_is_rim, self.tag_baseline_m,
                                       self.tag_original_depth_m, self.crater_diameter_m,
                                       self.erased))

    @staticmethod
    def estimate_nbytes(grid_size: int, num_layers: int = DEFAULT_NUM_LAYERS,
                        max_num_craters: int = 0, *, during_tally: bool = True) -> int:
        """Upper bound of the memory the layers need [bytes], with the tally's work arrays.

        ``n^2 L (13 B + 8 B while tallying, if every slot is full) + 9 B per crater``
        (plus the tally's per-crater outputs, about 100 B per crater).

        Examples
        --------
        >>> round(TagLayers.estimate_nbytes(2000, 10, 10**6, during_tally=False) / 1e6)
        529
        """
        slots = int(grid_size) ** 2 * int(num_layers)
        total = slots * SLOT_NBYTES + (int(max_num_craters) + 1) * CRATER_NBYTES
        if during_tally:
            total += slots * TALLY_NBYTES_PER_TAG + (int(max_num_craters) + 1) * 100
        return total

    def ensure_capacity(self, max_crater_id: int) -> None:
        """Grow the per-crater arrays in place so that ids up to `max_crater_id` fit."""
        if max_crater_id <= self.max_num_craters:
            return
        new_size = max(int(max_crater_id) + 1, 2 * self.crater_diameter_m.shape[0])
        diameter_m = np.zeros(new_size, dtype=np.float64)
        diameter_m[: self.crater_diameter_m.shape[0]] = self.crater_diameter_m
        erased = np.zeros(new_size, dtype=bool)
        erased[: self.erased.shape[0]] = self.erased
        self.crater_diameter_m, self.erased = diameter_m, erased

    def pixel_counts(self) -> np.ndarray:
        """Tagged pixels of every crater id, ``(max_num_craters + 1,)`` int64."""
        return np.bincount(self.tag_id.ravel(), minlength=self.crater_diameter_m.shape[0])


def tag_crater(layers: TagLayers, elevation_m: np.ndarray, *, pixel_size_m: float,
               x_m: float, y_m: float, diameter_m: float, crater_id: int,
               plane: tuple[float, float, float],
               cookie_cut_ratio: float = PAPER_COOKIE_CUT_RATIO) -> int:
    """Tag a just-formed crater into `layers`, cookie-cutting smaller craters; modify `layers` in place.

    Call this right after the crater's form is stamped (ctem-as-coded 1.3 step 10): the
    original depth stored is measured on `elevation_m` as it is now.

    Parameters
    ----------
    layers : TagLayers
        Modified in place (tags, ``crater_diameter_m[crater_id]``, the counters).
    elevation_m : (n, n) float64 ndarray
        Elevation just after formation [m].
    pixel_size_m : float
        Grid spacing [m].
    x_m, y_m : float
        Crater centre [m].
    diameter_m : float
        Final rim diameter [m].
    crater_id : int
        Unique id, >= 1.
    plane : (z0_m, dzdx, dzdy)
        Pre-impact mean plane at the centre [m] and its slopes [m/m]
        (``ctem._kernels.stamp.mean_plane``).
    cookie_cut_ratio : float
        Erase the tags of craters smaller than this times `diameter_m` (paper: 1; v1.1: 3).

    Returns
    -------
    num_tagged : int
        Pixels that hold the new crater's tag.

    Examples
    --------
    >>> layers = TagLayers.empty(16, num_layers=2)
    >>> z = np.zeros((16, 16))
    >>> tag_crater(layers, z, pixel_size_m=1.0, x_m=8.0, y_m=8.0, diameter_m=4.0,
    ...            crater_id=1, plane=(0.0, 0.0, 0.0))
    29
    """
    if not pixel_size_m > 0:
        raise UserError(f"surface.pixel_size_m: must be > 0 (got {pixel_size_m!r})")
    if not diameter_m > 0:
        raise UserError(f"diameter_m: must be > 0 (got {diameter_m!r})")
    if not cookie_cut_ratio >= 0:
        raise UserError(f"cookie_cut_ratio: must be >= 0 (got {cookie_cut_ratio!r})")
    if not crater_id >= 1:
        raise UserError(f"crater_id: must be >= 1 (got {crater_id!r})")
    if elevation_m.shape != layers.tag_id.shape[:2]:
        raise ValueError(f"elevation_m shape {elevation_m.shape} != tag grid {layers.tag_id.shape[:2]}")
    layers.ensure_capacity(crater_id)
    layers.crater_diameter_m[crater_id] = diameter_m
    z0_m, dzdx, dzdy = plane
    num_tagged, num_cut, num_dropped = _kernel.tag_crater(
        layers.tag_id, layers.tag_is_rim, layers.tag_baseline_m, layers.tag_original_depth_m,
        np.ascontiguousarray(elevation_m, dtype=np.float64), float(pixel_size_m), float(x_m),
        float(y_m), float(diameter_m), int(crater_id), float(z0_m), float(dzdx), float(dzdy),
        layers.crater_diameter_m, float(cookie_cut_ratio),
    )
    layers.num_cut += int(num_cut)
    layers.num_dropped += int(num_dropped)
    return int(num_tagged)


def footprint_radius_m(diameter_m: float, pixel_size_m: float) -> float:
    """Radius of a crater's tagged disk, ``max(1.05 D/2, D/2 + 1 px)`` [m] (paper Section 2.3.1).

    Examples
    --------
    >>> footprint_radius_m(1000.0, 6.0), footprint_radius_m(60.0, 6.0)
    (525.0, 36.0)
    """
    return float(_kernel.footprint_radius_m(float(diameter_m), float(pixel_size_m)))


__all__ = ["TagLayers", "tag_crater", "footprint_radius_m", "DEFAULT_NUM_LAYERS",
           "PAPER_COOKIE_CUT_RATIO"]
