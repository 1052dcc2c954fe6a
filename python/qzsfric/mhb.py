"""Multi-harmonic balance with the alternating frequency-time (AFT) scheme.

``qf.frf(iso, Z, omega=(w_min, w_max), harmonics=H)`` with ``H > 1`` (or ``aft=True``) uses the
residual, Hill's method and sampling rules of this module (the result assembly is shared with the
single-harmonic FRF).
Unknowns are the Fourier coefficients of the absolute motion
``x(theta) = [c0] + sum_k a_k sin(k theta) + b_k cos(k theta)``, ``theta = omega t``, over the odd
orders ``1, 3, ..., <= H`` (default: the symmetric isolator has no even harmonics) or the full set
``0..H`` (``full_harmonics=True``). ``H`` is the HIGHEST harmonic order, as in NLvib and pyHarm.

The element force is computed in the time domain by marching the QZS-spring Jenkins element over
one period, visiting the turning points of ``u`` between samples so that the force samples are
exact; the Jacobian is the exact derivative of that march (see ``rust/src/mhb/aft.rs``). The
number of samples per period defaults to ``N = max(256, 2^ceil(log2(32 H)))``
(:func:`default_samples`); every branch point carries ``aft_error``, the residual re-evaluated
with 2N samples over ``kv Z``, so a user can see that the result is converged in N.

Stability: Hill's method on the full harmonic set (size ``2(2H+1)`` after linearisation), the two
eigenvalues of smallest ``|Im|`` as Floquet exponents, and ``hill_accuracy`` (how far the siblings
``lambda +- i omega`` are from the computed spectrum, over omega).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _core
from .continuation import _check_z
from .isolator import Isolator

__all__ = [
    "default_samples",
    "harmonic_orders",
    "hill",
    "mhb_residual",
    "element_march",
]

# The multi-harmonic FRF result (MHBFRF, frf_mhb) and harmonic_convergence live with the
# single-harmonic one in the FRF result module; these names are kept here for old imports.
_MOVED = ("MHBFRF", "HarmonicConvergence", "frf_mhb", "harmonic_convergence")


def __getattr__(name: str) -> Any:
    if name in _MOVED:
        from . import _frf

        return getattr(_frf, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _check_harmonics(h: Any) -> int:
    if isinstance(h, bool) or not isinstance(h, (int, np.integer)) or not 1 <= h <= 200:
        raise ValueError(
            f"harmonics = {h!r} is invalid: allowed values are integers 1 <= harmonics <= 200 "
            "(highest harmonic order)"
        )
    return int(h)


def _check_samples(samples: Any, h: int) -> int:
    if samples is None:
        return int(_core.mhb_default_samples(h))
    lo = max(8, 2 * h + 2)
    if (
        isinstance(samples, bool)
        or not isinstance(samples, (int, np.integer))
        or not lo <= samples <= 65536
    ):
        raise ValueError(
            f"samples = {samples!r} is invalid: allowed values are integers "
            f"{lo} <= samples <= 65536 (time samples per period, at least 2 H + 2)"
        )
    return int(samples)


def default_samples(harmonics: int) -> int:
    """The documented rule ``N = max(256, 2^ceil(log2(32 H)))`` of time samples per period."""
    return int(_core.mhb_default_samples(_check_harmonics(harmonics)))


def harmonic_orders(harmonics: int, full: bool = False) -> tuple[list[int], bool]:
    """(orders k >= 1, mean included?) of the balanced set: odd orders up to H, or 0..H."""
    h = _check_harmonics(harmonics)
    return (list(range(1, h + 1)) if full else list(range(1, h + 1, 2))), bool(full)


def _first(orders_mean: tuple[list[int], bool]) -> int:
    """Column of a_1 in the coefficient vector."""
    return 1 if orders_mean[1] else 0


def mhb_residual(
    iso: Isolator,
    Z: float,
    q: ArrayLike,
    omega: float,
    harmonics: int,
    *,
    full_harmonics: bool = False,
    samples: int | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64], bool]:
    """AFT residual R [N] (n,), exact Jacobian dR/d(q, omega) (n, n+1) and the stuck flag.

    ``q``: coefficients of the absolute motion [m], layout ``[c0,] a_1, b_1, a_3, b_3, ...`` (see
    :func:`harmonic_orders`); ``omega`` [rad/s]."""
    h = _check_harmonics(harmonics)
    qq = np.ascontiguousarray(q, dtype=np.float64).ravel()
    n = _check_samples(samples, h)
    r, j, stuck = _core.mhb_residual(
        iso, _check_z(Z), qq, float(omega), (h, bool(full_harmonics), n)
    )
    return np.asarray(r), np.asarray(j), bool(stuck)


def element_march(
    iso: Isolator,
    Z: float,
    q: ArrayLike,
    harmonics: int,
    *,
    full_harmonics: bool = False,
    samples: int | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """(theta_j, F_j [N], dF_j/dq [N/m]) of the element force over one period of the steady loop
    for the motion with coefficients ``q`` [m]."""
    h = _check_harmonics(harmonics)
    n = _check_samples(samples, h)
    qq = np.ascontiguousarray(q, dtype=np.float64).ravel()
    f, dfdq = _core.mhb_march(iso, _check_z(Z), qq, h, bool(full_harmonics), n)
    return 2 * np.pi * np.arange(n) / n, np.asarray(f), np.asarray(dfdq)


def hill(
    iso: Isolator,
    omega: float,
    jacobian: ArrayLike,
    harmonics: int,
    *,
    full_harmonics: bool = True,
) -> tuple[NDArray[np.complex128], float, NDArray[np.complex128]]:
    """Hill's method for H harmonics: (two Floquet exponents [1/s], largest Re first; accuracy
    indicator [-]; whole spectrum [1/s]) from ``jacobian`` = dR/dq [N/m] on the layout."""
    w = float(omega)
    if not (math.isfinite(w) and w > 0):
        raise ValueError(f"omega = {omega!r} is invalid: allowed range is 0 < omega < inf [rad/s]")
    a = np.ascontiguousarray(jacobian, dtype=np.float64)
    if a.ndim != 2 or not np.isfinite(a).all():
        raise ValueError(f"jacobian must be a finite 2-d array, got shape {a.shape}")
    ex, acc, spec = _core.mhb_hill(
        a, iso.m, iso.c, w, _check_harmonics(harmonics), bool(full_harmonics)
    )
    return (
        np.array([complex(*z) for z in ex]),
        float(acc),
        np.array([complex(*z) for z in spec]),
    )
