"""A separately written event-located integrator of the isolator (test reference).

Nothing here calls qzsfric's integrator: scipy ``solve_ivp`` (DOP853) integrates one mode at a
time (stick: w frozen, F = g(u - w); slip +-1: F = +-slip_force, w = u -+ d) with terminal
events (stick -> slip where g(u - w) reaches +-slip_force; slip -> stick where u' returns to
zero), restarted at every event and at every sample of a sampled base (whose first-order hold
has a kink there). The spring and the slip deflection d (bisection) are written out here.

Relative coordinates: m u'' + c u' + F = -m z''(t).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp


def spring(iso, s):
    return (iso.kv + iso.kh * (1.0 - iso.L0 / np.sqrt(s * s + iso.a * iso.a))) * s


def slip_deflection(iso):
    """g(d) = slip_force by bisection (g monotone), to the last bit."""
    sf = iso.slip_force
    lo, hi = 0.0, 1e-3
    while spring(iso, hi) < sf:
        hi *= 2.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if mid in (lo, hi):
            break
        lo, hi = (mid, hi) if spring(iso, mid) < sf else (lo, mid)
    return lo if abs(spring(iso, lo) - sf) <= abs(spring(iso, hi) - sf) else hi


def simulate(iso, zdd, t_end, t_out, initial=(0.0, 0.0, 0.0), breaks=(), rtol=1e-12, atol=1e-15):
    """Integrate from t = 0 to t_end from (u, v, w) = initial.

    zdd(t): base acceleration [m/s^2] (smooth between consecutive ``breaks``); t_out: output
    times in [0, t_end]. Returns (samples, events): samples a dict of arrays t, u, v, w, force,
    slipping at t_out; events a list of (t, u, to_mode) with mode 0 stick, +-1 slip.
    """
    m, c, sf = iso.m, iso.c, iso.slip_force
    d = slip_deflection(iso) if math.isfinite(sf) else math.inf
    t_out = np.asarray(t_out, dtype=float)
    out = {k: np.full(t_out.size, np.nan) for k in ("u", "v", "w", "force")}
    out["slipping"] = np.zeros(t_out.size, dtype=bool)
    bps = [b for b in sorted(breaks) if 0.0 < b < t_end] + [t_end]
    u, v, w = map(float, initial)
    mode = 0
    s0 = u - w
    # slipping if the spring is at the slip force (to rounding: a state handed over from a
    # slip phase has u - w = +-d) and moving further
    if abs(spring(iso, s0)) >= sf * (1 - 1e-12) and v * s0 > 0:
        mode = 1 if s0 > 0 else -1
    t = 0.0
    events = []
    filled = np.zeros(t_out.size, dtype=bool)
    seg = 0
    while t < t_end:
        while bps[seg] <= t:
            seg += 1
        t1 = bps[seg]
        if mode == 0:
            wf = w

            def rhs(t, y, wf=wf):
                return [y[1], -zdd(t) - (c * y[1] + spring(iso, y[0] - wf)) / m]

            def e_pos(t, y, wf=wf):
                return spring(iso, y[0] - wf) - sf

            def e_neg(t, y, wf=wf):
                return -spring(iso, y[0] - wf) - sf

            e_pos.terminal = e_neg.terminal = True
            e_pos.direction = e_neg.direction = 1
            evs = [e_pos, e_neg]
        else:
            sig = mode

            def rhs(t, y, sig=sig):
                return [y[1], -zdd(t) - (c * y[1] + sig * sf) / m]

            def e_v(t, y):
                return y[1]

            e_v.terminal = True
            e_v.direction = -sig
            evs = [e_v]
        sol = solve_ivp(
            rhs,
            (t, t1),
            [u, v],
            method="DOP853",
            rtol=rtol,
            atol=atol,
            events=evs,
            dense_output=True,
        )
        assert sol.status in (0, 1), sol.message
        hit = [k for k, te in enumerate(sol.t_events) if len(te)]
        t_stop = float(sol.t_events[hit[0]][0]) if sol.status == 1 else t1
        sel = ~filled & (t_out >= t) & (t_out <= t_stop)
        if sel.any():
            y = sol.sol(t_out[sel])
            out["u"][sel], out["v"][sel] = y[0], y[1]
            if mode == 0:
                out["w"][sel] = w
                out["force"][sel] = spring(iso, y[0] - w)
            else:
                out["w"][sel] = y[0] - mode * d
                out["force"][sel] = mode * sf
                out["slipping"][sel] = True
            filled |= sel
        if sol.status == 1:
            y = sol.y_events[hit[0]][0]
            u, v = float(y[0]), float(y[1])
            if mode == 0:
                mode = 1 if hit[0] == 0 else -1
                w = u - mode * d
            else:
                w = u - mode * d
                v = 0.0
                mode = 0
            events.append((t_stop, u, mode))
        else:
            u, v = float(sol.y[0, -1]), float(sol.y[1, -1])
            if mode != 0:
                w = u - mode * d
        t = t_stop
        assert len(events) < 100_000
    assert filled.all()
    out["t"] = t_out
    return out, events


def stepped_sine(
    iso, Z, omegas, settle_cycles, record_cycles, points_per_cycle=4000, rtol=1e-12, atol=1e-15
):
    """The stepped-sine protocol, independently: each step starts at base phase 0 with the
    state of the last (u and w kept, the mass's absolute velocity kept, so the relative velocity
    jumps by -Z (omega_k - omega_{k-1})), runs settle + record whole cycles from rest at the
    first. Over the recorded cycles: |X1|, |U1| (rectangle rule on points_per_cycle samples per
    cycle, spectrally accurate for whole periods), x_max = max |x|, half peak-to-peak of x and
    mean of x (on the same samples: O((2 pi / points_per_cycle)^2) for the extremes)."""
    u = v = w = 0.0
    prev = None
    rows = []
    for om in omegas:
        if prev is not None:
            v -= Z * (om - prev)
        T = 2 * math.pi / om
        n_cyc = settle_cycles + record_cycles
        n_rec = record_cycles * points_per_cycle
        t_rec = settle_cycles * T + np.arange(n_rec + 1) * (T / points_per_cycle)

        def zdd(t, om=om):
            return -Z * om * om * math.sin(om * t)

        smp, ev = simulate(iso, zdd, n_cyc * T, t_rec, initial=(u, v, w), rtol=rtol, atol=atol)
        x = smp["u"] + Z * np.sin(om * t_rec)
        xr, ur, tr = x[:-1], smp["u"][:-1], t_rec[:-1]
        e = np.exp(-1j * om * tr)
        rows.append(
            dict(
                X1=2 * abs(np.mean(xr * e)),
                U1=2 * abs(np.mean(ur * e)),
                X_max=np.abs(x).max(),
                X_half_pp=0.5 * (x.max() - x.min()),
                x_mean=xr.mean(),
                events=len(ev),
                slipped=bool(smp["slipping"].any()),
            )
        )
        u, v, w = smp["u"][-1], smp["v"][-1], smp["w"][-1]
        prev = om
    return {k: np.array([r[k] for r in rows]) for k in rows[0]}
