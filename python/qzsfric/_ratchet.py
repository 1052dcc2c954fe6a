"""Where the contact is safe: the ratchet-free base amplitude of an isolator with a static load."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .isolator import Isolator

__all__ = ["ratchet_free_amplitude", "ratchet_free_over_window"]

# samples of the first-harmonic quadrature of g(S sin psi): the integrand is smooth and
# periodic, so the trapezoid rule converges geometrically (256 points: exact to rounding for
# S up to several a)
_NPSI = 256
# the search for the smallest amplitude of the base over stretch amplitudes S >= S_near spans
# S_near .. _SPAN S_near on a geometric grid, refined at the best grid point
_SPAN = 400.0
_GRID = 4000


def _first_harmonic(iso: Isolator, s: NDArray[np.float64]) -> NDArray[np.float64]:
    """(1/pi) int_0^2pi g(S sin psi) sin psi dpsi [N] for each S."""
    psi = 2 * np.pi * np.arange(_NPSI) / _NPSI
    sp = np.sin(psi)
    x = s[:, None] * sp[None, :]
    g = (iso.kv + iso.kh * (1.0 - iso.L0 / np.sqrt(x * x + iso.a * iso.a))) * x
    return 2.0 * np.mean(g * sp[None, :], axis=1)


def _base_amplitude(iso: Isolator, s: NDArray[np.float64], w: float) -> NDArray[np.float64]:
    """Base amplitude Z [m] whose stuck (frictionless) single-harmonic steady state has the
    relative amplitude S at omega = w: ``(F1(S) - m w^2 S)^2 + (c w S)^2 = (m w^2 Z)^2``."""
    mw2 = iso.m * w * w
    return np.hypot(_first_harmonic(iso, s) - mw2 * s, iso.c * w * s) / mw2


def ratchet_free_amplitude(iso: Isolator, omega: ArrayLike) -> NDArray[np.float64]:
    """Largest base amplitude Z [m] at which the contact never slips in any stable steady state.

    While the contact sticks the isolator is the frictionless QZS oscillator in the stretch s,
    so no stable steady state slips as long as every stable state of that oscillator keeps s
    inside the stuck band ``[s_dn, s_up]`` (``iso.slip_thresholds``; with a static load the
    lower threshold is the nearer one, ``S_near = min(-s_dn, s_up)``). With the single-harmonic
    amplitude equation of the stuck oscillator, ``Z(S)`` is explicit; the answer at each omega
    is the infimum of ``Z(S)`` over ``S >= S_near``. This minds the folds in Z: at frequencies
    above the backbone the resonant branch appears at its fold (the local minimum of ``Z(S)``)
    with a stretch far beyond the threshold, at a base amplitude well below the one at which the
    non-resonant branch reaches it; the middle branch (``dZ/dS < 0``) is unstable.

    Parameters
    ----------
    iso : Isolator
        With friction (``0 < slip_force < inf``) and the design payload
        (``payload_mismatch = 0``).
    omega : float or array
        Excitation frequencies [rad/s], each ``0 < omega < inf``.

    Returns
    -------
    array
        Z [m] per omega (same shape as ``omega``). Just above it the payload ratchets (with a
        static load), just below it the contact stays stuck. Single-harmonic accuracy: the
        stretch's higher harmonics shift the boundary by about 1 % near the resonance (see the
        tests for the measured shift against a seven-harmonic balance).

    Examples
    --------
    >>> import qzsfric as qf
    >>> iso = qf.Isolator.paper().with_deadweight()
    >>> z = qf.ratchet_free_amplitude(iso, [0.1 * iso.omega_n, 0.3 * iso.omega_n])
    >>> bool(z[1] < z[0])
    True
    """
    if not isinstance(iso, Isolator):
        raise TypeError(f"iso must be a qzsfric.Isolator, got {type(iso).__name__}")
    if not iso.has_friction:
        raise ValueError(
            f"slip_force = {iso.slip_force!r} is invalid: allowed range is 0 < slip_force < inf "
            "[N] (without a contact nothing slips)"
        )
    dw = float(getattr(iso, "payload_mismatch", 0.0))
    if dw != 0.0:
        raise ValueError(
            f"payload_mismatch = {dw!r} is invalid: allowed value is 0 [N] (the ratchet-free "
            "amplitude is computed for the design payload)"
        )
    load = float(getattr(iso, "static_load", 0.0))
    if not load < iso.slip_force:
        raise ValueError(
            f"static_load = {load!r} is invalid: allowed range is 0 <= static_load < slip_force"
            f" = {iso.slip_force!r} [N] (the contact cannot hold the load at rest)"
        )
    w = np.asarray(omega, dtype=float)
    flat = w.ravel()
    if flat.size == 0 or not np.all(np.isfinite(flat) & (flat > 0)):
        bad: Any = flat[~(np.isfinite(flat) & (flat > 0))]
        raise ValueError(
            f"omega = {bad[0] if bad.size else omega!r} is invalid: allowed range is "
            "0 < omega < inf [rad/s]"
        )
    grid = _stretch_grid(iso)
    f1 = _first_harmonic(iso, grid)
    out = np.array([_free_at(iso, grid, f1, float(wi)) for wi in w.ravel()])
    return out.reshape(w.shape)


def _stretch_grid(iso: Isolator) -> NDArray[np.float64]:
    """The stretch amplitudes S_near .. _SPAN S_near searched for the smallest base amplitude."""
    s_dn, s_up = iso.slip_thresholds
    s_near = min(-s_dn, s_up)
    return s_near * np.geomspace(1.0, _SPAN, _GRID)


def _free_at(iso: Isolator, grid: NDArray[np.float64], f1: NDArray[np.float64], wi: float) -> float:
    """The ratchet-free amplitude [m] at omega = wi [rad/s], from the first harmonics ``f1`` of
    the spring force on ``grid`` (``_first_harmonic(iso, grid)``, computed once per design)."""
    mw2 = iso.m * wi * wi
    z = np.hypot(f1 - mw2 * grid, iso.c * wi * grid) / mw2
    k = int(np.argmin(z))
    best = float(z[k])
    if k < grid.size - 1:
        # golden-section refinement of the minimum (Z smooth in S), also between the first two
        # grid points: the minimum may lie inside that interval (or on S_near, to which the
        # search then converges)
        lo, hi = float(grid[max(k - 1, 0)]), float(grid[k + 1])
        g = (math.sqrt(5.0) - 1.0) / 2.0
        a, b = hi - g * (hi - lo), lo + g * (hi - lo)
        za = float(_base_amplitude(iso, np.array([a]), wi)[0])
        zb = float(_base_amplitude(iso, np.array([b]), wi)[0])
        for _ in range(60):
            if za < zb:
                hi, b, zb = b, a, za
                a = hi - g * (hi - lo)
                za = float(_base_amplitude(iso, np.array([a]), wi)[0])
            else:
                lo, a, za = a, b, zb
                b = lo + g * (hi - lo)
                zb = float(_base_amplitude(iso, np.array([b]), wi)[0])
        best = min(best, za, zb)
    return best


def ratchet_free_over_window(
    iso: Isolator, window: tuple[float, float], n_omega: int = 65
) -> tuple[float, float]:
    """The smallest ratchet-free amplitude over a frequency window: (Z [m], omega [rad/s]).

    ``min over w_min <= omega <= w_max`` of :func:`ratchet_free_amplitude`: a base amplitude
    at or below it never makes a stable steady state slip (with a static load: ratchet)
    anywhere in the window. Found on a geometric grid of ``n_omega`` frequencies, refined by a
    bounded scalar search between the grid neighbours of the smallest (the minimum is smooth
    in omega there, or sits on a window edge, which the grid holds exactly). The same checks
    of ``iso`` as :func:`ratchet_free_amplitude`.
    """
    from scipy.optimize import minimize_scalar

    w_lo, w_hi = float(window[0]), float(window[1])
    ratchet_free_amplitude(iso, w_lo)  # the checks of the isolator, one message each
    grid = _stretch_grid(iso)
    f1 = _first_harmonic(iso, grid)
    w = np.geomspace(w_lo, w_hi, n_omega)
    zw = np.array([_free_at(iso, grid, f1, float(x)) for x in w])
    k = int(np.argmin(zw))
    best = (float(zw[k]), float(w[k]))
    if 0 < k < n_omega - 1:
        r = minimize_scalar(
            lambda x: _free_at(iso, grid, f1, float(x)),
            bounds=(float(w[k - 1]), float(w[k + 1])),
            method="bounded",
            options={"xatol": 1e-10 * w_hi},
        )
        if float(r.fun) < best[0]:
            best = (float(r.fun), float(r.x))
    return best
