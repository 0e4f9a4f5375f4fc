"""Numeric values of the atoms, remembered by the content of their arguments.

After every step the loop checks the bounds (:func:`singval.iterate.points.breaks_bounds`) and certifies the
point: CVXPY evaluates each atom once per constraint and per ``value`` read, and the check takes the singular
values of every stack itself; before this memo an 8k-tet bend spent 4.7 s of 10.1 s there (26 steps, two
checks of each step's point, pyinstrument), the same SVDs and ``eigvalsh`` of the same arrays again and again.
A key is the arrays' shapes and a blake2b digest of their bytes, so a changed value is never served stale.
Standard library and numpy only: the atoms, the loop, the rotations and the ADMM share it.
"""

from __future__ import annotations

import hashlib
from collections import OrderedDict
from collections.abc import Callable

import numpy as np

__all__ = ["content_key", "keep", "remembered", "singular_values"]

#: results kept (the last ones computed): the σmax and σmin stacks of a point and of the point before it
SIZE = 8

_store: OrderedDict[tuple, np.ndarray] = OrderedDict()


def content_key(tag: str, *arrays: np.ndarray) -> tuple:
    """A key for ``arrays`` (C-contiguous float) by shape and content."""
    h = hashlib.blake2b(digest_size=16)
    for a in arrays:
        h.update(a.data)
    return (tag, tuple(a.shape for a in arrays), h.digest())


def remembered(tag: str, fn: Callable[..., np.ndarray], *arrays: np.ndarray) -> np.ndarray:
    """``fn(*arrays)`` (read-only), computed once per content of ``arrays`` while among the last :data:`SIZE`."""
    args = tuple(np.ascontiguousarray(a, dtype=float) for a in arrays)
    key = content_key(tag, *args)
    out = _store.get(key)
    if out is None:
        return _put(key, fn(*args))
    _store.move_to_end(key)
    return out


def keep(tag: str, value: np.ndarray, *arrays: np.ndarray) -> None:
    """Remember ``value`` as the result for ``arrays`` under ``tag`` (a caller that computed it on the way:
    :func:`singval.rotations.polar` keeps the singular values of its SVD)."""
    args = tuple(np.ascontiguousarray(a, dtype=float) for a in arrays)
    _put(content_key(tag, *args), np.array(value, dtype=float))


def _put(key: tuple, value: np.ndarray) -> np.ndarray:
    """Store ``value`` (made read-only) under ``key``, dropping the oldest beyond :data:`SIZE`; returns it."""
    out = np.asarray(value)
    out.setflags(write=False)
    _store[key] = out
    while len(_store) > SIZE:
        _store.popitem(last=False)
    return out


def _svd_values(A: np.ndarray) -> np.ndarray:
    return np.linalg.svd(A, compute_uv=False)


def singular_values(A: np.ndarray) -> np.ndarray:
    """Singular values of ``A`` (..., d, d), descending along the last axis, shape (..., d); numpy's SVD, remembered."""
    return remembered("svd", _svd_values, A)
