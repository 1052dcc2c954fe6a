"""The QZS dry-friction element under harmonic relative motion u = U sin(psi).

All functions take the RELATIVE amplitude U [m] (the paper writes x for it in section 2.2;
see the errata page of the documentation), vectorised over U.

With a static load through the contact (``iso.static_load > 0``) the slip thresholds are
asymmetric, ``g(s) = static_load -+ slip_force`` at ``iso.slip_thresholds = (s_dn, s_up)``;
the loop then has a mean force and even harmonics (:func:`element_harmonics`), and slips iff
``2 U > s_up - s_dn``.
"""

from __future__ import annotations

import math
from typing import Literal, overload

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _core
from .isolator import Isolator, _as_array

__all__ = [
    "element_harmonics",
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


def _static(iso: Isolator) -> bool:
    """True when the element has the asymmetric thresholds of a static load."""
    if iso.static_load == 0.0:
        return False
    if iso.static_load >= iso.slip_force:
        raise ValueError(
            f"static_load = {iso.static_load!r} is invalid: allowed range is 0 <= static_load < "
            f"slip_force = {iso.slip_force!r} [N] (a larger load slides the payload: the contact "
            "cannot hold it at rest)"
        )
    return True


def slip_offset(iso: Isolator, U: ArrayLike) -> NDArray[np.float64] | float:
    """Slip offset w0 of the steady loop [m]: the slider position at the top of u = U sin(psi).

    U - d when U > d, else 0.0 (stuck). With a static load, starting stuck at w = 0:
    ``U - s_up`` when the loop slips or the first rise slipped up, ``-U - s_dn`` when only the
    first fall slipped down (the loop shakes down below), else 0.0."""
    if _static(_check_iso(iso)):
        s_dn, s_up = iso.slip_thresholds
        flat, shape, scalar = _check_amplitudes(U)
        out = np.where(
            (2 * flat > s_up - s_dn) | (flat > s_up),
            flat - s_up,
            np.where(-flat < s_dn, -flat - s_dn, 0.0),
        ).reshape(shape)
        return float(out) if scalar else out
    d = slip_deflection(iso)
    flat, shape, scalar = _check_amplitudes(U)
    out = np.where(flat > d, flat - d, 0.0).reshape(shape)
    return float(out) if scalar else out


def transition_angle(iso: Isolator, U: ArrayLike) -> NDArray[np.float64] | float:
    """Stick -> negative-slip transition angle psi1 in (pi/2, 3pi/2) [rad] (NaN when stuck).

    Uses the well-conditioned psi1 = 3pi/2 - 2 asin(sqrt(w0/U)) (errata item 5); the loop sticks on
    [pi/2, psi1], slips negatively on [psi1, 3pi/2] and mirrors on the second half period.
    With a static load, ``psi1 = pi/2 + 2 asin(sqrt((s_up - s_dn)/(2U)))`` (NaN when the loop
    is stuck, ``2U <= s_up - s_dn``)."""
    if _static(_check_iso(iso)):
        s_dn, s_up = iso.slip_thresholds
        flat, shape, scalar = _check_amplitudes(U)
        with np.errstate(invalid="ignore", divide="ignore"):
            h = np.where(2 * flat > s_up - s_dn, 0.5 * (s_up - s_dn) / flat, np.nan)
            out = (0.5 * math.pi + 2.0 * np.arcsin(np.sqrt(h))).reshape(shape)
        return float(out) if scalar else out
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

    With a static load (``iso.static_load > 0``) these are the first harmonic of the
    asymmetric loop from :func:`element_harmonics` (Gauss-Legendre on the stick arcs; the
    ``"closed"`` method has no counterpart there and is refused).
    """
    iso = _check_iso(iso)
    if method not in ("analytic", "quadrature", "closed"):
        raise ValueError(
            f'method = {method!r} is invalid: allowed values are "analytic", "quadrature", "closed"'
        )
    flat, shape, scalar = _check_amplitudes(U)
    if _static(iso):
        if method == "closed":
            raise ValueError(
                'method = "closed" is invalid with static_load > 0: allowed values are '
                '"analytic", "quadrature"'
            )
        _, ca, sb, dfs, dfc = _core.element_harmonics(iso, 0.0, flat, 1)
        res = (sb, ca, dfs, dfc)
    else:
        res = _core.fourier_coefficients(iso, flat, method)
    out = [np.asarray(r).reshape(shape) for r in res]
    if scalar:
        out = [float(r) for r in out]
    return tuple(out) if derivatives else (out[0], out[1])


def hysteresis_loop(
    iso: Isolator, U: float, n: int = 721, *, u0: float = 0.0
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The steady hysteresis loop under u = u0 + U sin(psi), psi from 0 to 2 pi (n points).

    Returns (u [m], F [N]). Fully stuck for U <= d (then F = g(u), no area); otherwise two
    stick arcs and two slip plateaus at +-slip_force. With a static load the plateaus are at
    ``static_load -+ slip_force`` and the loop slips iff ``2U > s_up - s_dn``; a stuck loop
    starting at w = 0 shakes down to the threshold it reached first. ``u0`` [m] (mean relative
    motion) matters only for a stuck loop with a static load; it must be 0 without one."""
    iso = _check_iso(iso)
    flat, _, scalar = _check_amplitudes(U)
    if not scalar and flat.size != 1:
        raise ValueError(f"U must be a single amplitude, got an array of shape {np.shape(U)}")
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 2 or n > 10_000_000:
        raise ValueError(f"n = {n!r} is invalid: allowed range is integers 2 <= n <= 1e7")
    amp = float(flat[0])
    psi = np.linspace(0.0, 2.0 * math.pi, int(n))
    if isinstance(u0, bool) or not isinstance(u0, (int, float, np.integer, np.floating)):
        raise TypeError(f"u0 must be a real number, got {type(u0).__name__} {u0!r}")
    if not math.isfinite(float(u0)):
        raise ValueError(f"u0 = {float(u0)!r} is invalid: allowed range is -inf < u0 < inf [m]")
    if _static(iso):
        F = np.asarray(_core.loop_force_static(iso, float(u0), amp, psi))
    else:
        if u0 != 0.0:
            raise ValueError(
                f"u0 = {float(u0)!r} is invalid without a static load: allowed value is 0.0 [m]"
            )
        F = np.asarray(_core.loop_force(iso, amp, psi))
    return float(u0) + amp * np.sin(psi), F


def element_harmonics(
    iso: Isolator, U: ArrayLike, harmonics: int = 3, *, u0: float = 0.0
) -> tuple[NDArray[np.float64] | float, NDArray[np.float64], NDArray[np.float64]]:
    """Mean and harmonics of the steady element force under u = u0 + U sin(psi).

    ``F(psi) ~ A0 + sum_k a_k cos(k psi) + b_k sin(k psi)``, k = 1..harmonics, over one period
    of the steady loop (see :func:`hysteresis_loop`), with the asymmetric thresholds of the
    static load (and the symmetric ones without it, where A0 and the even orders vanish).
    The slip plateaus are integrated in closed form and each stick arc, between the exact
    break points, by 20-point composite Gauss-Legendre on panels no longer than a/4 in spring
    stretch (exponential convergence; about 1e-15 relative to the slip force).

    Parameters
    ----------
    iso : Isolator
    U : float or array
        Relative amplitude [m], >= 0.
    harmonics : int
        Highest order H, 1 <= H <= 1000.
    u0 : float
        Mean relative motion [m] (matters only for a stuck loop with a static load).

    Returns
    -------
    (A0, a, b): A0 [N] of U's shape; a, b [N] of shape U.shape + (H,), a[..., k-1] = a_k.
    """
    iso = _check_iso(iso)
    if (
        isinstance(harmonics, bool)
        or not isinstance(harmonics, (int, np.integer))
        or not 1 <= harmonics <= 1000
    ):
        raise ValueError(
            f"harmonics = {harmonics!r} is invalid: allowed range is integers "
            "1 <= harmonics <= 1000"
        )
    if isinstance(u0, bool) or not isinstance(u0, (int, float, np.integer, np.floating)):
        raise TypeError(f"u0 must be a real number, got {type(u0).__name__} {u0!r}")
    if not math.isfinite(float(u0)):
        raise ValueError(f"u0 = {float(u0)!r} is invalid: allowed range is -inf < u0 < inf [m]")
    _static(iso)
    flat, shape, scalar = _check_amplitudes(U)
    h = int(harmonics)
    mean, ca, sb, _, _ = _core.element_harmonics(iso, float(u0), flat, h)
    A0 = np.asarray(mean).reshape(shape)
    a = np.asarray(ca).reshape(shape + (h,))
    b = np.asarray(sb).reshape(shape + (h,))
    return (float(A0) if scalar else A0), a, b
