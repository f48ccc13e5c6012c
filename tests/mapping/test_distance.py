"""Distance transforms that do not depend on what the heap held before (OpenCV's IPP path
read scratch memory it had not written: clearances differed in the last bits from process
to process, and episodes with ``PYTHONHASHSEED``)."""

from __future__ import annotations

import ctypes
import ctypes.util
import threading

import cv2
import numpy as np
import pytest

from reflex_gym.mapping.clearance import clearance_from_cells
from reflex_gym.mapping.distance import chamfer_distance_cells, exact_distance_cells
from reflex_gym.mapping.occupancy import FREE, OCCUPIED, UNKNOWN


def _libc() -> ctypes.CDLL:
    name = ctypes.util.find_library("c")
    if name is None:
        pytest.skip("no C library to dirty the heap with")
    libc = ctypes.CDLL(name)
    libc.malloc.restype = ctypes.c_void_p
    libc.malloc.argtypes = [ctypes.c_size_t]
    libc.free.argtypes = [ctypes.c_void_p]
    return libc


def _dirty_heap(libc: ctypes.CDLL, byte: int) -> None:
    """Fill blocks of the sizes a transform's scratch buffer takes with ``byte`` and free
    them, so the next allocation of that size finds garbage."""
    blocks = []
    for n in (1 << 14, 1 << 16, 1 << 17, 1 << 18, 1 << 20):
        p = libc.malloc(n)
        ctypes.memset(p, byte, n)
        blocks.append(p)
    for p in blocks:
        libc.free(p)


def _mask() -> np.ndarray:
    m = np.full((100, 100), 255, np.uint8)
    m[32:49, 36:78] = 0  # the block of OpenCV issue 24082
    m[80, 5:95] = 0
    return m


def _exact(mask: np.ndarray) -> np.ndarray:
    """The true Euclidean distance to the nearest zero cell, by brute force."""
    zy, zx = np.nonzero(mask == 0)
    yy, xx = np.mgrid[: mask.shape[0], : mask.shape[1]]
    d2 = (yy[..., None] - zy) ** 2 + (xx[..., None] - zx) ** 2
    return np.sqrt(d2.min(axis=2).astype(np.float64)).astype(np.float32)


def test_exact_distance_is_exact_whatever_the_heap_held() -> None:
    libc = _libc()
    mask = _mask()
    want = _exact(mask)
    for byte in (0x11, 0x7F, 0xA5, 0xFF):
        _dirty_heap(libc, byte)
        got = exact_distance_cells(mask)
        np.testing.assert_array_equal(got, want)  # IPP's path: inexact on every one


def test_chamfer_distance_is_the_same_whatever_the_heap_held() -> None:
    libc = _libc()
    mask = np.full((300, 300), 255, np.uint8)
    mask[32:49, 36:78] = 0
    mask[200:210, 5:290] = 0
    first = chamfer_distance_cells(mask)
    assert abs(float(first[100, 100]) - float(_exact(mask)[100, 100])) < 0.02 * 60
    for byte in (0x11, 0xA5, 0xFF):
        _dirty_heap(libc, byte)
        np.testing.assert_array_equal(chamfer_distance_cells(mask), first)


def test_clearance_is_the_same_whatever_the_heap_held() -> None:
    libc = _libc()
    cells = np.full((120, 140), UNKNOWN, np.uint8)
    cells[10:110, 10:130] = FREE
    cells[10, 10:130] = cells[109, 10:130] = OCCUPIED
    cells[40:70, 60] = OCCUPIED
    # passable: the free cells (no specks to fill); the clearance from the exact distances
    want = _exact(np.where(cells == FREE, 255, 0).astype(np.uint8))
    want -= 0.5
    np.maximum(want, 0.0, out=want)
    want *= 0.05
    assert want[25, 60] == np.float32((15 - 0.5) * np.float32(0.05))  # 15 rows below a wall
    for byte in (0x33, 0xC3):
        _dirty_heap(libc, byte)
        np.testing.assert_array_equal(clearance_from_cells(cells, 0.05), want)


def test_ipp_switch_is_restored_and_other_threads_untouched() -> None:
    before = cv2.ipp.useIPP()
    seen: list[bool] = []
    exact_distance_cells(_mask())
    assert cv2.ipp.useIPP() == before
    t = threading.Thread(target=lambda: seen.append(cv2.ipp.useIPP()))
    t.start()
    t.join()
    assert seen == [before]


def test_a_mask_of_the_wrong_type_is_refused() -> None:
    with pytest.raises(ValueError, match="uint8"):
        exact_distance_cells(np.ones((4, 4), bool))
