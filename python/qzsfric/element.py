"""The QZS dry-friction element under harmonic relative motion u = U sin(psi).

All functions take the RELATIVE amplitude U [m] (the paper writes x for it in section 2.2;
see the errata page of the documentation), vectorised over U.
"""

from __future__ import annotations

import math
from typing import Literal, overload

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _core
from .isolator import Isolator, _as_array

__all__ = [
    "fourier_coefficients",
    "hysteresis_loop",
    "slip_deflection",
    "slip_offset",
    "transition_angle",
]

Method = Literal["analytic", "quadrature", "closed"]


def _check_iso(iso: object) -> Isolator:
    if not isinstance(iso, Isolator):
        raise TypeError(f"iso must be a qzsfric.Isolator, got {type(iso).__name__}")
    return iso


def _check_amplitudes(U: ArrayLike) -> tuple[NDArray[np.float64], tuple[int, ...], bool]:
    flat, shape, scalar = _as_array(U, "U")
    bad = ~(np.isfinite(flat) & (flat >= 0))
    if bad.any():
        v = float(flat[np.argmax(bad)])
        raise ValueError(
            f"U = {v!r} is invalid: allowed range is 0 <= U < inf [m] (relative amplitude)"
        )
    return flat, shape, scalar


def slip_deflection(iso: Isolator) -> float:
    """Spring deflection d = g^-1(slip_force) at which the contact slips [m]; inf without friction.

    The element stays fully stuck iff U <= d. Raises ValueError for a bistable geometry with
    finite slip force (d not unique)."""
    return _check_iso(iso).slip_deflection


def slip_offset(iso: Isolator, U: ArrayLike) -> NDArray[np.float64] | float:
    """Slip offset w0 of the steady stick-slip loop [m]: U - d when U > d, else 0.0 (stuck)."""
    d = slip_deflection(iso)
    flat, shape, scalar = _check_amplitudes(U)
    out = np.where(flat > d, flat - d, 0.0).reshape(shape)
    return float(out) if scalar else out


def transition_angle(iso: Isolator, U: ArrayLike) -> NDArray[np.float64] | float:
    """Stick -> negative-slip transition angle psi1 in (pi/2, 3pi/2) [rad] (NaN when stuck).

    Uses the well-conditioned psi1 = 3pi/2 - 2 asin(sqrt(w0/U)) (errata item 5); the loop sticks on
    [pi/2, psi1], slips negatively on [psi1, 3pi/2] and mirrors on the second half period."""
    d = slip_deflection(iso)
    flat, shape, scalar = _check_amplitudes(U)
    with np.errstate(invalid="ignore", divide="ignore"):
        w0 = np.where(flat > d, flat - d, np.nan)
        out = (1.5 * math.pi - 2.0 * np.arcsin(np.sqrt(w0 / flat))).reshape(shape)
    return float(out) if scalar else out


@overload
def fourier_coefficients(
    iso: Isolator, U: ArrayLike, method: Method = ..., *, derivatives: Literal[False] = ...
) -> tuple[NDArray[np.float64] | float, NDArray[np.float64] | float]: ...
@overload
def fourier_coefficients(
    iso: Isolator, U: ArrayLike, method: Method = ..., *, derivatives: Literal[True]
) -> tuple[NDArray[np.float64] | float, ...]: ...
def fourier_coefficients(iso, U, method="analytic", *, derivatives=False):  # type: ignore[no-untyped-def]
    """First-harmonic coefficients of the element force in the phase of u = U sin(psi).

    ``F(psi) ~ f_s sin(psi) + f_c cos(psi)`` with ``f_s = (1/pi) int F sin``,
    ``f_c = (1/pi) int F cos`` over one period of the steady loop.

    Parameters
    ----------
    iso : Isolator
    U : float or array
        Relative amplitude [m], >= 0.
    method : {"analytic", "quadrature", "closed"}
        ``"analytic"`` (default): closed forms where they are accurate, series or quadrature
        where they lose digits, accurate to about 1e-15 relative for U from 1e-6 a to 100 a:
        fully stuck, a power series in (U/a)^2 for U < 0.3 a (eq 22 cancels there at exact QZS)
        and Carlson's R_D form of eq 22 above; stick-slip, f_c = (4 muN/pi)(1 - d/U) exactly and
        f_s by 24-point composite Gauss-Legendre on the smooth stick arc (the Appendix closed
        form loses up to 1e-7). ``"quadrature"``: Gauss-Legendre everywhere. ``"closed"``: the
        paper's closed forms without switching (for comparison).
    derivatives : bool
        Also return df_s/dU and df_c/dU [N/m] (for Jacobians).

    Returns
    -------
    (f_s, f_c) [N], or (f_s, f_c, df_s/dU, df_c/dU) with ``derivatives=True``. Floats for a
    scalar U, arrays of U's shape otherwise. ``f_c >= 0``; ``pi U f_c`` is the energy dissipated
    per cycle [J].
    """
    iso = _check_iso(iso)
    flat, shape, scalar = _check_amplitudes(U)
    res = _core.fourier_coefficients(iso, flat, method)  # checks method (the one place)
    out = [np.asarray(r).reshape(shape) for r in res]
    if scalar:
        out = [float(r) for r in out]
    return tuple(out) if derivatives else (out[0], out[1])


def hysteresis_loop(
    iso: Isolator, U: float, n: int = 721
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The steady hysteresis loop under u = U sin(psi), psi from 0 to 2 pi (n points).

    Returns (u [m], F [N]). Fully stuck for U <= d (then F = g(u), no area); otherwise two
    stick arcs and two slip plateaus at +-slip_force."""
    iso = _check_iso(iso)
    flat, _, scalar = _check_amplitudes(U)
    if not scalar and flat.size != 1:
        raise ValueError(f"U must be a single amplitude, got an array of shape {np.shape(U)}")
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 2 or n > 10_000_000:
        raise ValueError(f"n = {n!r} is invalid: allowed range is integers 2 <= n <= 1e7")
    u0 = float(flat[0])
    psi = np.linspace(0.0, 2.0 * math.pi, int(n))
    F = np.asarray(_core.loop_force(iso, u0, psi))
    return u0 * np.sin(psi), F
