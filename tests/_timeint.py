"""Brute-force steady-state time integration of the base-excited isolator (test reference).

Independent of the harmonic balance: fixed-step classical RK4 on the relative motion
``m u'' + c u' + F = m omega^2 Z sin(omega t)`` with the friction element by return mapping:
within a step the slip ``w`` is frozen and the force clipped, ``F = clip(g(u - w), -muN, muN)``
(exact in stick, and in slip where ``|g| >= muN``); after each step ``w`` is updated,
``w <- u -+ d`` when ``|u - w| > d``. Many frequencies are integrated at once (numpy arrays), each
with ``steps`` steps per period, for whole periods until the first harmonic of ``x`` over the
last period changes by less than ``tol`` (relative) from the period before.

The spring is written in the cancellation-free form used by the library's own reference
(``s (k0 + kg s^2 / (r (r + a))))``, ``r = hypot(s, a)``) so exact QZS keeps its digits.
"""

from __future__ import annotations

import math

import numpy as np


def spring(iso, s):
    a = iso.a
    r = np.hypot(s, a)
    k0 = iso.kv + iso.kh * (1 - iso.L0 / a)
    kg = iso.kh * iso.L0 / a
    return s * (k0 + kg * s * s / (r * (r + a)))


def steady_state(
    iso, Z, omegas, u0, v0, w0, steps=2000, tol=1e-9, min_periods=20, max_periods=4000
):
    """First-harmonic coefficients (Xs, Xc) of the absolute motion and (x_max - x_min)/2 over the
    last period, per frequency, from the initial relative state (u0, v0, w0) at t = 0.

    Returns (Xs, Xc, half_pp, periods_used, last_change)."""
    w = np.asarray(omegas, dtype=float)
    u = np.array(u0, dtype=float)
    v = np.array(v0, dtype=float)
    sl = np.array(w0, dtype=float)
    m, c, sf = iso.m, iso.c, iso.slip_force
    # slip deflection d of the spring (g monotone): bisection, 200 halvings
    if math.isinf(sf):
        d = math.inf
    else:
        lo, hi = 0.0, 1.0
        while spring(iso, hi) < sf:
            hi *= 2
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if spring(iso, mid) < sf else (lo, mid)
        d = 0.5 * (lo + hi)
    h = 2 * np.pi / w / steps
    th = 2 * np.pi * np.arange(steps) / steps
    sin_t, cos_t = np.sin(th), np.cos(th)

    def acc(t_phase, uu, vv):
        f = np.clip(spring(iso, uu - sl), -sf, sf)
        return (m * w * w * Z * np.sin(t_phase) - c * vv - f) / m

    prev = None
    change = np.full(len(w), np.inf)
    xs = xc = hpp = None
    for period in range(max_periods):
        xs_acc = np.zeros(len(w))
        xc_acc = np.zeros(len(w))
        xmax = np.full(len(w), -np.inf)
        xmin = np.full(len(w), np.inf)
        for j in range(steps):
            ph = th[j]
            x = u + Z * sin_t[j]
            xs_acc += x * sin_t[j]
            xc_acc += x * cos_t[j]
            np.maximum(xmax, x, out=xmax)
            np.minimum(xmin, x, out=xmin)
            dph = 2 * np.pi / steps
            k1u, k1v = v, acc(ph, u, v)
            k2u, k2v = v + 0.5 * h * k1v, acc(ph + 0.5 * dph, u + 0.5 * h * k1u, v + 0.5 * h * k1v)
            k3u, k3v = v + 0.5 * h * k2v, acc(ph + 0.5 * dph, u + 0.5 * h * k2u, v + 0.5 * h * k2v)
            k4u, k4v = v + h * k3v, acc(ph + dph, u + h * k3u, v + h * k3v)
            u = u + h / 6 * (k1u + 2 * k2u + 2 * k3u + k4u)
            v = v + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
            s = u - sl
            sl = np.where(s > d, u - d, np.where(s < -d, u + d, sl))
        xs, xc = 2 * xs_acc / steps, 2 * xc_acc / steps
        hpp = 0.5 * (xmax - xmin)
        amp = np.hypot(xs, xc)
        if prev is not None:
            change = np.abs(amp - prev) / amp
            if period >= min_periods and (change < tol).all():
                break
        prev = amp
    return xs, xc, hpp, period + 1, change
