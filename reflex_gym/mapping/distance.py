"""Distance transforms of grids that give the same answer in every process.

OpenCV's ``cv2.distanceTransform`` hands the work to Intel IPP where the wheel carries it
(x86-64). IPP's exact transform reads part of its scratch buffer before writing it
(OpenCV issue 24082), so its distances differ in the last bits from process to process with
what the heap held before: the same map gave clearances 1 unit in the last place apart, a
planned route a cell apart and an episode 1.2 mm apart after 48 moves, depending on
``PYTHONHASHSEED``. OpenCV's own code gives the exact Euclidean distance (the square root of
an integer, correctly rounded) at about the same speed, on every machine, so
:func:`exact_distance_cells` turns IPP off for the call (OpenCV keeps that switch per thread:
other threads are not touched). IPP's 5 x 5 chamfer transform gives the same values whatever
the heap held (the tests check it) and is 2.4 times faster than OpenCV's own, so
:func:`chamfer_distance_cells` keeps it (its values differ slightly from those of a build
without IPP, as a chamfer's rounding may).
"""

from __future__ import annotations

import cv2
import numpy as np

__all__ = ["chamfer_distance_cells", "exact_distance_cells"]


def _check_mask(mask: np.ndarray) -> None:
    if mask.ndim != 2 or mask.dtype != np.uint8:
        raise ValueError(f"mask must be a 2-D uint8 array, got {mask.ndim}-D {mask.dtype}")


def exact_distance_cells(mask: np.ndarray) -> np.ndarray:
    """(H, W) float32: for each non-zero cell of the uint8 ``mask``, the Euclidean distance
    in cells (centre to centre) to the nearest zero cell; 0 at the zero cells, and a large
    value (OpenCV's) everywhere when there is none. Exact: the correctly rounded square root
    of the integer squared distance, the same in every process (IPP off for the call)."""
    _check_mask(mask)
    ipp = getattr(cv2, "ipp", None)  # (a build without IPP may lack the switch)
    was = ipp is not None and ipp.useIPP()
    if was:
        ipp.setUseIPP(False)
    try:
        return cv2.distanceTransform(mask, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    finally:
        if was:
            ipp.setUseIPP(True)


def chamfer_distance_cells(mask: np.ndarray) -> np.ndarray:
    """:func:`exact_distance_cells` approximated by OpenCV's 5 x 5 chamfer mask (within 2 %,
    faster): the same value in every process (with IPP where the build has it: see the
    module docstring)."""
    _check_mask(mask)
    return cv2.distanceTransform(mask, cv2.DIST_L2, 5)
