"""Matplotlib figures (imported lazily; the Agg backend is fine for files)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from .element import fourier_coefficients, hysteresis_loop
from .isolator import Isolator


def _axes(ax: Any) -> Any:
    if ax is None:
        import matplotlib.pyplot as plt

        _, ax = plt.subplots(figsize=(6.4, 4.4), constrained_layout=True)
    return ax


def plot_hysteresis(
    iso: Isolator, amplitudes: Sequence[float], ax: Any = None, n: int = 721
) -> Any:
    """Steady loops F(u) of the friction element for several relative amplitudes U [m]."""
    ax = _axes(ax)
    for U in amplitudes:
        u, F = hysteresis_loop(iso, U, n)
        ax.plot(1e3 * u, F, label=f"U = {1e3 * U:.3g} mm")
    ax.axhline(iso.slip_force, color="0.6", lw=0.8, ls="--")
    ax.axhline(-iso.slip_force, color="0.6", lw=0.8, ls="--")
    ax.set_xlabel("relative displacement u [mm]")
    ax.set_ylabel("element force F [N]")
    ax.set_title(f"QZS dry-friction element, slip force {iso.slip_force:g} N")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    return ax


def plot_fourier(iso: Isolator, U: np.ndarray, ax: Any = None) -> Any:
    """f_s and f_c of the element versus relative amplitude U (log axes), slip onset marked."""
    ax = _axes(ax)
    fs, fc = fourier_coefficients(iso, U)
    ax.loglog(1e3 * U, np.abs(fs), label="|f_s| (in phase)")
    ax.loglog(1e3 * U, np.where(np.asarray(fc) > 0, fc, np.nan), label="f_c (dissipative)")
    if iso.has_friction:
        ax.axvline(1e3 * iso.slip_deflection, color="0.5", ls=":", label="U = d (slip onset)")
    ax.set_xlabel("relative amplitude U [mm]")
    ax.set_ylabel("first-harmonic coefficient [N]")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3, which="both")
    return ax
