"""Where the contact is safe: the ratchet-free base amplitude of an isolator with a static load."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .isolator import Isolator

__all__ = ["ratchet_free_amplitude"]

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
    s_dn, s_up = iso.slip_thresholds
    s_near = min(-s_dn, s_up)
    grid = s_near * np.geomspace(1.0, _SPAN, _GRID)
    out = np.empty(flat.size)
    for i, wi in enumerate(flat):
        z = _base_amplitude(iso, grid, float(wi))
        k = int(np.argmin(z))
        best = float(z[k])
        if 0 < k < grid.size - 1:
            # golden-section refinement of the interior minimum (Z smooth in S)
            lo, hi = float(grid[k - 1]), float(grid[k + 1])
            g = (math.sqrt(5.0) - 1.0) / 2.0
            a, b = hi - g * (hi - lo), lo + g * (hi - lo)
            za = float(_base_amplitude(iso, np.array([a]), float(wi))[0])
            zb = float(_base_amplitude(iso, np.array([b]), float(wi))[0])
            for _ in range(60):
                if za < zb:
                    hi, b, zb = b, a, za
                    a = hi - g * (hi - lo)
                    za = float(_base_amplitude(iso, np.array([a]), float(wi))[0])
                else:
                    lo, a, za = a, b, zb
                    b = lo + g * (hi - lo)
                    zb = float(_base_amplitude(iso, np.array([b]), float(wi))[0])
            best = min(best, za, zb)
        out[i] = best
    return out.reshape(w.shape)
