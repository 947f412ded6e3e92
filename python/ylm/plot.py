"""Pictures of function approximation, as the lecture draws them (matplotlib).

- :func:`approximation`: a function G, its approximation Σ cᵢBᵢ, the scaled basis
  functions cᵢBᵢ that sum to it, and the error G − Σ cᵢBᵢ in a panel below.
- :func:`basis_functions`: every Bᵢ of a basis.
- :func:`gram`: the Gram matrix ⟨Bᵢ|Bⱼ⟩ as an image.
- :func:`convergence`: the L2 error against n for several bases.

matplotlib is imported on first use, so ``import ylm`` does not need it. Every function
takes an optional ``ax`` (or ``axes``) to draw into and returns the figure and axes.
"""

from __future__ import annotations

from typing import Any, Callable, Mapping, Optional, Sequence

import numpy as np

from .basis import Basis
from .errors import ArgumentError

__all__ = ["approximation", "basis_functions", "gram", "convergence"]


def _plt() -> Any:
    import matplotlib.pyplot as plt

    return plt


def _interval(basis: Basis) -> tuple[float, float]:
    if basis.domain is None:
        raise ArgumentError(f"{type(basis).__name__} lives on the sphere; these plots draw interval bases")
    return basis.domain


def approximation(
    basis: Basis,
    f: Callable[[np.ndarray], Any],
    coeffs: Optional[np.ndarray] = None,
    *,
    axes: Optional[Sequence[Any]] = None,
    n_points: int = 600,
    show_basis: bool = True,
    show_error: bool = True,
    title: Optional[str] = None,
) -> tuple[Any, Any]:
    """Draw G, its best approximation, the scaled basis functions, and the error.

    Parameters
    ----------
    basis : ylm.basis.Basis on an interval
    f : callable, (N,) → (N,)
    coeffs : ndarray (n,), optional
        Defaults to ``basis.fit(f)``.
    axes : (ax_top, ax_error), optional
        Where to draw; by default a new figure with two stacked panels (one if
        ``show_error`` is false).

    Returns
    -------
    (figure, axes) with axes a tuple of one or two matplotlib Axes.
    """
    a, b = _interval(basis)
    c = basis.fit(f) if coeffs is None else np.asarray(coeffs, dtype=np.float64)
    x = np.linspace(a, b, int(n_points))
    g = np.asarray(f(x), dtype=np.float64)
    approx = basis.synthesis(c, x)
    plt = _plt()
    if axes is None:
        if show_error:
            fig, axs = plt.subplots(2, 1, sharex=True, figsize=(7, 5), gridspec_kw={"height_ratios": [3, 1]})
            axes = tuple(axs)
        else:
            fig, ax = plt.subplots(figsize=(7, 4))
            axes = (ax,)
    else:
        axes = tuple(axes)
        fig = axes[0].figure
    top = axes[0]
    if show_basis:
        vals = basis.eval(x) * c[None, :]
        for i in range(basis.n):
            top.plot(x, vals[:, i], color="0.6", lw=0.8, alpha=0.8, label="$c_i B_i$" if i == 0 else None)
    top.plot(x, g, color="black", lw=2.0, label="$G$")
    top.plot(x, approx, color="tab:red", lw=1.6, ls="--", label=r"$\sum_i c_i B_i$")
    err = basis.l2_error(f, c)
    top.set_title(title or f"{type(basis).__name__}, n = {basis.n}: L2 error {err.absolute:.3g} (relative {err.relative:.3g})")
    top.legend(loc="best", fontsize="small")
    top.axhline(0.0, color="0.85", lw=0.8, zorder=0)
    if show_error and len(axes) > 1:
        axes[1].plot(x, g - approx, color="tab:blue", lw=1.2)
        axes[1].axhline(0.0, color="0.85", lw=0.8, zorder=0)
        axes[1].set_ylabel(r"$G - \sum c_i B_i$")
        axes[1].set_xlabel("x")
    else:
        top.set_xlabel("x")
    return fig, axes


def basis_functions(basis: Basis, *, ax: Optional[Any] = None, n_points: int = 600) -> tuple[Any, Any]:
    """Draw every basis function Bᵢ on its interval."""
    a, b = _interval(basis)
    x = np.linspace(a, b, int(n_points))
    v = basis.eval(x)
    plt = _plt()
    if ax is None:
        fig, ax = plt.subplots(figsize=(7, 3.5))
    else:
        fig = ax.figure
    for i in range(basis.n):
        ax.plot(x, v[:, i], lw=1.2)
    ax.set_title(f"{type(basis).__name__} basis, n = {basis.n}")
    ax.set_xlabel("x")
    return fig, ax


def gram(basis: Basis, *, ax: Optional[Any] = None) -> tuple[Any, Any]:
    """Show the Gram matrix ⟨Bᵢ|Bⱼ⟩ as an image, with its condition number."""
    m = basis.gram()
    plt = _plt()
    if ax is None:
        fig, ax = plt.subplots(figsize=(4.5, 4))
    else:
        fig = ax.figure
    lim = float(np.max(np.abs(m))) or 1.0
    im = ax.imshow(m, cmap="RdBu_r", vmin=-lim, vmax=lim)
    fig.colorbar(im, ax=ax)
    ax.set_title(f"Gram matrix, κ = {basis.condition_number:.3g}")
    return fig, ax


def convergence(
    families: Mapping[str, Callable[[int], Basis]],
    f: Callable[[np.ndarray], Any],
    ns: Sequence[int],
    *,
    ax: Optional[Any] = None,
) -> tuple[Any, Any, dict[str, np.ndarray]]:
    """Plot the relative L2 error of the best approximation against n.

    Parameters
    ----------
    families : mapping name → (n → basis), e.g. ``{"tent": lambda n: Tent(n, (0, 2))}``
    f : callable
    ns : the sizes n

    Returns
    -------
    (figure, axes, errors) where errors maps each name to the (len(ns),) relative errors.
    """
    plt = _plt()
    if ax is None:
        fig, ax = plt.subplots(figsize=(6, 4))
    else:
        fig = ax.figure
    out: dict[str, np.ndarray] = {}
    for name, make in families.items():
        errs = []
        for n in ns:
            basis = make(int(n))
            errs.append(basis.l2_error(f, basis.fit(f)).relative)
        out[name] = np.array(errs)
        ax.semilogy(list(ns), np.maximum(out[name], 1e-17), marker="o", label=name)
    ax.set_xlabel("n (number of basis functions)")
    ax.set_ylabel("relative L2 error")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    return fig, ax, out
