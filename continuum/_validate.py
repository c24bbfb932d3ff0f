"""Checks at the door: each raises ValueError naming the argument, its value and the range."""

from __future__ import annotations

import numpy as np


def _show(value) -> str:
    arr = np.asarray(value)
    if arr.ndim == 0:
        return repr(arr.item())
    bad = arr.ravel()
    return f"array of shape {arr.shape} (min {np.nanmin(bad)!r}, max {np.nanmax(bad)!r})" if np.isfinite(bad).any() else f"array of shape {arr.shape} with no finite value"


def check_nonnegative(name: str, value) -> np.ndarray:
    """A finite number (or array) >= 0."""
    arr = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(arr)) or np.any(arr < 0):
        raise ValueError(f"{name} = {_show(value)}: must be finite and >= 0")
    return arr


def check_positive(name: str, value) -> np.ndarray:
    """A finite number (or array) > 0."""
    arr = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        raise ValueError(f"{name} = {_show(value)}: must be finite and > 0")
    return arr


def check_fraction(name: str, value, *, open_interval: bool = False) -> np.ndarray:
    """A concentration: finite and in [0, 1], or in (0, 1) with ``open_interval``."""
    arr = np.asarray(value, dtype=float)
    if open_interval:
        ok = np.all(np.isfinite(arr)) and np.all(arr > 0) and np.all(arr < 1)
        allowed = "in the open interval (0, 1)"
    else:
        ok = np.all(np.isfinite(arr)) and np.all(arr >= 0) and np.all(arr <= 1)
        allowed = "in [0, 1]"
    if not ok:
        raise ValueError(f"{name} = {_show(value)}: must be finite and {allowed}")
    return arr


def check_int_at_least(name: str, value, minimum: int) -> int:
    """An integer >= minimum."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise ValueError(f"{name} = {value!r}: must be an integer >= {minimum}")
    return int(value)


def check_times(name: str, value) -> np.ndarray:
    """A non-empty 1D array of finite times >= 0, strictly increasing."""
    arr = np.atleast_1d(np.asarray(value, dtype=float))
    if arr.ndim != 1 or arr.size == 0:
        raise ValueError(f"{name} = {_show(value)}: must be a non-empty 1D sequence of times")
    if not np.all(np.isfinite(arr)) or np.any(arr < 0):
        raise ValueError(f"{name} = {_show(value)}: times must be finite and >= 0")
    if np.any(np.diff(arr) <= 0):
        i = int(np.argmax(np.diff(arr) <= 0))
        raise ValueError(
            f"{name}: times must be strictly increasing, but {name}[{i}] = {arr[i]!r} "
            f">= {name}[{i + 1}] = {arr[i + 1]!r}"
        )
    return arr
