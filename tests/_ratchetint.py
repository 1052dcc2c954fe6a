"""A separately written event-located integrator of the isolator with a static load through the
contact (test reference for the ratchet).

Nothing here calls qzsfric: scipy ``solve_ivp`` (DOP853) integrates one mode at a time (stick:
w frozen, F = g(u - w); slip up/down: F = static_load +- slip_force, w = u - s_up / u - s_dn)
with terminal events (stick -> slip where g(u - w) reaches a threshold force; slip -> stick
where u' returns to zero), restarted at every event. The spring, the threshold stretches
(bisection), the modes and the switches are those of ``_deadweight_int.py``.

Relative coordinates: m u'' + c u' + g(s) = -m z''(t) - payload_mismatch, s = u - w.
"""

from __future__ import annotations

import math

import numpy as np
from _deadweight_int import mode_system, switch, thresholds
from scipy.integrate import solve_ivp


def harmonic_drift(iso, Z, omega, cycles, record, initial=(0.0, 0.0, 0.0), rtol=1e-11, atol=1e-14):
    """Base z = Z sin(omega t) from (u, u', w) = initial for ``cycles`` periods; returns the mean
    slip per cycle over the last ``record`` cycles [m] (w at whole periods), the slip of each
    of those cycles, and the number of events."""
    f_dn, f_up, s_dn, s_up = thresholds(iso)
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
        rhs, evs = mode_system(iso, zdd, mode, w, f_dn, f_up)
        sol = solve_ivp(rhs, (t, t1), [u, v], method="DOP853", rtol=rtol, atol=atol, events=evs)
        assert sol.status in (0, 1), sol.message
        if sol.status == 1:
            hit = [k for k, te in enumerate(sol.t_events) if len(te)][0]
            t = float(sol.t_events[hit][0])
            u, v = map(float, sol.y_events[hit][0])
            n_ev += 1
            mode, w, v = switch(mode, hit, u, v, s_dn, s_up)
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
