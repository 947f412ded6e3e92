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


def interleaved_ms(fns, repeats, inner=1):
    """Median milliseconds of one call of each function of the dict ``fns``, timed in turn:
    one untimed warm-up call each, then ``repeats`` rounds in which every function runs
    ``inner`` times. On a shared machine whose speed drifts (other tenants, stolen CPU
    time), ratios of interleaved medians are far steadier than ratios of medians taken one
    after another."""
    for f in fns.values():
        f()
    ts = {k: [] for k in fns}
    for _ in range(repeats):
        for k, f in fns.items():
            t0 = time.perf_counter()
            for _ in range(inner):
                f()
            ts[k].append((time.perf_counter() - t0) / inner)
    return {k: 1e3 * float(np.median(v)) for k, v in ts.items()}
