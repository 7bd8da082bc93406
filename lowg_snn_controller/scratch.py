"""Reusable temporary buffers.

On this class of machine a fresh 1 MB numpy array costs several times more than the
arithmetic done on it (page faults on first touch), so intermediate results that never
leave a function are written into per-thread buffers kept here. Contract: a buffer's
content is undefined when handed out, it is only valid until the same ``(slot, shape,
dtype)`` is asked for again, and it must never be returned to a caller (arrays returned by
the public API are always fresh).
"""
from __future__ import annotations

import threading

import numpy as np

_LOCAL = threading.local()
_MAX_BUFFERS = 64


def scratch(slot: str, shape: tuple[int, ...], dtype=np.float64) -> np.ndarray:
    """Per-thread temporary buffer for ``slot`` (a name unique to one use site)."""
    pool = getattr(_LOCAL, 'pool', None)
    if pool is None:
        pool = _LOCAL.pool = {}
    key = (slot, tuple(shape), np.dtype(dtype).str)
    buffer = pool.get(key)
    if buffer is None:
        if len(pool) >= _MAX_BUFFERS:
            pool.clear()
        buffer = pool[key] = np.empty(shape, dtype=dtype)
    return buffer
