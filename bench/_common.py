"""Timing shared by the bench scripts: the median over repeats after one warm-up call.

Machines here are shared and noisy, so every table quotes medians (never a mean or a
minimum), measured in the same process for ylm and its peers.
"""

from __future__ import annotations

import time

import numpy as np


def median_seconds(f, repeats, inner=1):
    """Median seconds of one call of ``f`` over ``repeats`` timings of ``inner`` calls
    each, after one untimed warm-up call (first-use allocation, caches, JIT of peers)."""
    f()
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(inner):
            f()
        ts.append((time.perf_counter() - t0) / inner)
    return float(np.median(ts))


def median_ms(f, repeats, inner=1):
    """:func:`median_seconds` in milliseconds."""
    return 1e3 * median_seconds(f, repeats, inner)


def median_us(f, repeats, inner=1):
    """:func:`median_seconds` in microseconds."""
    return 1e6 * median_seconds(f, repeats, inner)
