"""A separately written event-located integrator of the isolator with a static load through
the contact and a payload mismatch (test reference; copy-adapted from ``_eventint.py``; its
modes, events and switches are also those of ``_ratchetint.py``).

Nothing here calls qzsfric: scipy ``solve_ivp`` (DOP853) integrates one mode at a time with
terminal events, restarted at every event:

* stick (w frozen): m u'' + c u' + g(u - w) = -m z'' - dW, until g(u - w) reaches L + muN
  (slip up) or L - muN (slip down);
* slip up/down: the spring force is L + muN / L - muN (stretch frozen at s_up / s_dn, w = u - s),
  until u' returns to zero.

Thresholds s_dn, s_up by bisection on the textbook spring. L = static_load, dW =
payload_mismatch, muN = slip_force.
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp


def spring(iso, s):
    return (iso.kv + iso.kh * (1.0 - iso.L0 / np.sqrt(s * s + iso.a * iso.a))) * s


def inverse(iso, f):
    """g(s) = f by bisection (g monotone), to the last bit."""
    lo, hi = -1e-3, 1e-3
    while spring(iso, hi) < f:
        hi *= 2.0
    while spring(iso, lo) > f:
        lo *= 2.0
    for _ in range(400):
        mid = 0.5 * (lo + hi)
        if mid in (lo, hi):
            break
        lo, hi = (mid, hi) if spring(iso, mid) < f else (lo, mid)
    return lo if abs(spring(iso, lo) - f) <= abs(spring(iso, hi) - f) else hi


def thresholds(iso):
    """(f_dn, f_up, s_dn, s_up): the slip forces L -+ muN and their stretches."""
    f_dn, f_up = iso.static_load - iso.slip_force, iso.static_load + iso.slip_force
    return f_dn, f_up, inverse(iso, f_dn), inverse(iso, f_up)


def mode_system(iso, zdd, mode, w, f_dn, f_up):
    """(rhs, terminal events) of ``mode`` (0 stick with w frozen, +1/-1 slip up/down) for
    y = (u, u'); in stick event 0 is the slip up, event 1 the slip down."""
    m, c, dw = iso.m, iso.c, iso.payload_mismatch
    if mode == 0:

        def rhs(t, y):
            return [y[1], -zdd(t) - (c * y[1] + spring(iso, y[0] - w) + dw) / m]

        def e_up(t, y):
            return spring(iso, y[0] - w) - f_up

        def e_dn(t, y):
            return f_dn - spring(iso, y[0] - w)

        e_up.terminal = e_dn.terminal = True
        e_up.direction = e_dn.direction = 1
        return rhs, [e_up, e_dn]
    f = f_up if mode > 0 else f_dn

    def rhs(t, y):
        return [y[1], -zdd(t) - (c * y[1] + f + dw) / m]

    def e_v(t, y):
        return y[1]

    e_v.terminal = True
    e_v.direction = -mode
    return rhs, [e_v]


def switch(mode, hit, u, v, s_dn, s_up):
    """(mode, w, v) after event ``hit`` of ``mode`` at (u, v): stick -> slip keeps v, the
    slider on the threshold; slip -> stick at u' = 0 (set exactly)."""
    if mode == 0:
        mode = 1 if hit == 0 else -1
        return mode, u - (s_up if mode > 0 else s_dn), v
    return 0, u - (s_up if mode > 0 else s_dn), 0.0


def simulate(iso, zdd, t_end, t_out, rtol=1e-12, atol=1e-15):
    """From rest (u = u' = w = 0) to t_end; returns dict of arrays t, u, v, w at t_out and the
    number of events."""
    f_dn, f_up, s_dn, s_up = thresholds(iso)
    t_out = np.asarray(t_out, dtype=float)
    out = {k: np.full(t_out.size, np.nan) for k in ("u", "v", "w")}
    u = v = w = 0.0
    mode = 0
    t = 0.0
    n_events = 0
    filled = np.zeros(t_out.size, dtype=bool)
    while t < t_end:
        rhs, evs = mode_system(iso, zdd, mode, w, f_dn, f_up)
        sol = solve_ivp(
            rhs, (t, t_end), [u, v], method="DOP853", rtol=rtol, atol=atol, events=evs,
            dense_output=True,
        )  # fmt: skip
        assert sol.status in (0, 1), sol.message
        hit = [k for k, te in enumerate(sol.t_events) if len(te)]
        t_stop = float(sol.t_events[hit[0]][0]) if sol.status == 1 else t_end
        sel = ~filled & (t_out >= t) & (t_out <= t_stop)
        if sel.any():
            y = sol.sol(t_out[sel])
            out["u"][sel], out["v"][sel] = y[0], y[1]
            out["w"][sel] = w if mode == 0 else y[0] - (s_up if mode > 0 else s_dn)
            filled |= sel
        if sol.status == 1:
            y = sol.y_events[hit[0]][0]
            u = float(y[0])
            mode, w, v = switch(mode, hit[0], u, float(y[1]), s_dn, s_up)
            n_events += 1
        else:
            u, v = float(sol.y[0, -1]), float(sol.y[1, -1])
        t = t_stop
        assert n_events < 200_000
    assert filled.all()
    out["t"] = t_out
    return out, n_events
