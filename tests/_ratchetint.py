"""A separately written event-located integrator of the isolator with a static load through the
contact (test reference for the ratchet).

Nothing here calls qzsfric: scipy ``solve_ivp`` (DOP853) integrates one mode at a time (stick:
w frozen, F = g(u - w); slip up/down: F = static_load +- slip_force, w = u - s_up / u - s_dn)
with terminal events (stick -> slip where g(u - w) reaches a threshold force; slip -> stick
where u' returns to zero), restarted at every event. The spring and the threshold stretches
(bisection) are written out here.

Relative coordinates: m u'' + c u' + g(s) = -m z''(t) - payload_mismatch, s = u - w.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp


def spring(iso, s):
    return (iso.kv + iso.kh * (1.0 - iso.L0 / np.sqrt(s * s + iso.a * iso.a))) * s


def inverse(iso, f):
    """g(s) = f by bisection (g monotone, odd)."""
    sign = 1.0 if f >= 0 else -1.0
    f = abs(f)
    lo, hi = 0.0, 1e-3
    while spring(iso, hi) < f:
        hi *= 2.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if mid in (lo, hi):
            break
        lo, hi = (mid, hi) if spring(iso, mid) < f else (lo, mid)
    return sign * 0.5 * (lo + hi)


def harmonic_drift(iso, Z, omega, cycles, record, initial=(0.0, 0.0, 0.0), rtol=1e-11, atol=1e-14):
    """Base z = Z sin(omega t) from (u, u', w) = initial for ``cycles`` periods; returns the mean
    slip per cycle over the last ``record`` cycles [m] (w at whole periods), the slip of each
    of those cycles, and the number of events."""
    m, c = iso.m, iso.c
    load, sf, dw = iso.static_load, iso.slip_force, iso.payload_mismatch
    f_dn, f_up = load - sf, load + sf
    s_dn, s_up = inverse(iso, f_dn), inverse(iso, f_up)
    T = 2 * math.pi / omega
    t_end = cycles * T
    marks = [k * T for k in range(cycles - record, cycles + 1)]
    u, v, w = map(float, initial)
    mode = 0
    t = 0.0
    n_ev = 0
    w_marks = []
    mi = 0

    def zdd(t):
        return -Z * omega * omega * math.sin(omega * t)

    while t < t_end * (1 - 1e-15):
        # next mark
        while mi < len(marks) and marks[mi] < t - 1e-12 * T:
            mi += 1
        t1 = marks[mi] if mi < len(marks) and marks[mi] > t else t_end
        if mi < len(marks) and abs(marks[mi] - t) <= 1e-12 * T:
            w_marks.append(w if mode == 0 else u - (s_up if mode > 0 else s_dn))
            mi += 1
            continue
        if mode == 0:
            wf = w

            def rhs(t, y, wf=wf):
                return [y[1], -zdd(t) - (c * y[1] + spring(iso, y[0] - wf) + dw) / m]

            def e_up(t, y, wf=wf):
                return spring(iso, y[0] - wf) - f_up

            def e_dn(t, y, wf=wf):
                return f_dn - spring(iso, y[0] - wf)

            e_up.terminal = e_dn.terminal = True
            e_up.direction = e_dn.direction = 1
            evs = [e_up, e_dn]
        else:
            fb = f_up if mode > 0 else f_dn

            def rhs(t, y, fb=fb):
                return [y[1], -zdd(t) - (c * y[1] + fb + dw) / m]

            def e_v(t, y):
                return y[1]

            e_v.terminal = True
            e_v.direction = -mode
            evs = [e_v]
        sol = solve_ivp(rhs, (t, t1), [u, v], method="DOP853", rtol=rtol, atol=atol, events=evs)
        assert sol.status in (0, 1), sol.message
        if sol.status == 1:
            hit = [k for k, te in enumerate(sol.t_events) if len(te)][0]
            t = float(sol.t_events[hit][0])
            u, v = map(float, sol.y_events[hit][0])
            n_ev += 1
            if mode == 0:
                mode = 1 if hit == 0 else -1
                w = u - (s_up if mode > 0 else s_dn)
            else:
                w = u - (s_up if mode > 0 else s_dn)
                v = 0.0
                mode = 0
        else:
            t = t1
            u, v = float(sol.y[0, -1]), float(sol.y[1, -1])
            if mode != 0:
                w = u - (s_up if mode > 0 else s_dn)
        assert n_ev < 1_000_000
    if mi < len(marks):
        w_marks.append(w if mode == 0 else u - (s_up if mode > 0 else s_dn))
    wm = np.asarray(w_marks)
    per = np.diff(wm)
    return float((wm[-1] - wm[0]) / (len(wm) - 1)), per, n_ev
