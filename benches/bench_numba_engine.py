"""Benchmark (not a test): qzsfric's time integration against a plain numba engine.

The plain alternative is what a competent engineer writes in an afternoon: an event-located
Dormand-Prince 5(4) integrator for this isolator, compiled with numba (``pip install numba``; a
benchmark-only dependency, never imported by the package or the tests). It uses the same
tableau (FSAL, 4th-order dense output), the same scaled RMS error norm, the same PI controller
(beta = 0.04, safety 0.9, factors in [0.2, 10], no growth after a rejection), the same
Hairer-Norsett-Wanner starting step, steps that end on every excitation sample (the base
acceleration is a first-order hold, linear on each step), the same tolerances and the same events
and restarts as qzsfric:

* stick -> slip when |g(u - w)| reaches the slip force; it slips if the velocity (or, at zero
  velocity, the slip acceleration) points outward, the spring stretch frozen at +-d exactly;
* slip -> stick when u' reaches zero and the stick acceleration keeps the force inside the
  friction cone, w = u -+ d.

An event is detected by a sign change of its function between the two ends of a step and
located by Illinois regula falsi on the dense output to 1e-15 of the step (qzsfric also looks
inside the step through Bernstein bounds; with one step per 0.2 ms sample the two agree here,
which the check below asserts through the event counts).

The script first checks the engine against qzsfric on the same record: the RMS of the absolute
acceleration within 1e-7 relative (both are 5th-order solutions at rtol 1e-8 whose global error
on this chaotic stick-slip record is measured at ~1e-9..1e-8 relative), the stick->slip and
slip->stick counts within 0.5 % and the accepted steps within 1 %, and fails loudly if not.
It prints the largest scaled error of two cheaper embedded pairs (Bogacki-Shampine 3(2) and the
classical 4th-order method, three and four right-hand sides per step) at 1, 2 and 4 steps per
sample: whether fewer stages per sample could meet the same tolerances. Then it times,
alternated in one run (medians; on a shared 2-vCPU machine the ratios are the numbers to read):
numba with 5 kHz output, numba with the RMS only, the floor of the method (``stages_only``: one
Dormand-Prince step per sample of the stick equation and its error norm, nothing else; what any
engine of this model must do per step at least), ``qf.simulate`` with 5 kHz output,
``qf.simulate`` in summary mode, and ``qf.simulate_many`` with 4 records (summary mode) per run.

Run: python benches/bench_numba_engine.py [--repeat 7] [--duration 100]
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import sys
import time

import numpy as np
import qzsfric as qf
from scipy import signal

try:
    import numba
except ImportError:  # pragma: no cover - benchmark-only dependency
    sys.exit("numba is not installed: pip install numba (benchmark-only dependency)")

G = 9.81

# Dormand-Prince 5(4) (the tableau of rust/src/ode/tableau.rs).
C2, C3, C4, C5 = 1 / 5, 3 / 10, 4 / 5, 8 / 9
A21 = 1 / 5
A31, A32 = 3 / 40, 9 / 40
A41, A42, A43 = 44 / 45, -56 / 15, 32 / 9
A51, A52, A53, A54 = 19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729
A61, A62, A63, A64, A65 = 9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656
B1, B3, B4, B5, B6 = 35 / 384, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84
E1, E3, E4, E5, E6, E7 = (
    -71 / 57600,
    71 / 16695,
    -71 / 1920,
    17253 / 339200,
    -22 / 525,
    1 / 40,
)
# Dense output: y(t0 + th h) = y0 + h sum_j k_j (P[j][0] th + P[j][1] th^2 + ...).
P = np.array(
    [
        [1.0, -8048581381 / 2820520608, 8663915743 / 2820520608, -12715105075 / 11282082432],
        [0.0, 0.0, 0.0, 0.0],
        [0.0, 131558114200 / 32700410799, -68118460800 / 10900136933, 87487479700 / 32700410799],
        [0.0, -1754552775 / 470086768, 14199869525 / 1410260304, -10690763975 / 1880347072],
        [
            0.0,
            127303824393 / 49829197408,
            -318862633887 / 49829197408,
            701980252875 / 199316789632,
        ],
        [0.0, -282668133 / 205662961, 2019193451 / 616988883, -1453857185 / 822651844],
        [0.0, 40617522 / 29380423, -110615467 / 29380423, 69997945 / 29380423],
    ]
)


@numba.njit(cache=True, inline="always")
def _g(s, kv, kh, a, l0):
    return (kv + kh * (1.0 - l0 / math.sqrt(s * s + a * a))) * s


@numba.njit(cache=True, inline="always")
def _rhs(u, v, base, mode, w, p):
    m, c, sf, kv, kh, a, l0 = p[0], p[1], p[2], p[3], p[4], p[5], p[6]
    if mode == 0:
        f = _g(u - w, kv, kh, a, l0)
    else:
        f = mode * sf
    return -base - (c * v + f) / m


@numba.njit(cache=True)
def _dense(y0, q, th):
    return y0 + th * (q[0] + th * (q[1] + th * (q[2] + th * q[3])))


@numba.njit(cache=True)
def _event_value(kind, q0, qu, qv, w, th, p):
    # kind: +1 / -1 threshold g(s) = +-sf (value > 0 past it); 2 / -2 velocity zero in slip+/-.
    if kind == 1 or kind == -1:
        u = _dense(q0[0], qu, th)
        return kind * _g(u - w, p[3], p[4], p[5], p[6]) - p[2]
    v = _dense(q0[1], qv, th)
    return -(kind // 2) * v


@numba.njit(cache=True)
def _locate(kind, q0, qu, qv, w, p, f1):
    """Illinois regula falsi for the root of the event function on theta in (0, 1]."""
    lo, hi = 0.0, 1.0
    flo = _event_value(kind, q0, qu, qv, w, 0.0, p)
    if flo > 0.0:
        flo = 0.0
    fhi = f1
    side = 0
    for _ in range(200):
        if hi - lo <= 1e-15:
            break
        if fhi == flo:
            x = 0.5 * (lo + hi)
        else:
            x = (lo * fhi - hi * flo) / (fhi - flo)
        if not (lo < x < hi):
            x = 0.5 * (lo + hi)
        fx = _event_value(kind, q0, qu, qv, w, x, p)
        if fx > 0.0:
            hi, fhi = x, fx
            if side == -1:
                flo *= 0.5
            side = -1
        else:
            lo, flo = x, fx
            if side == 1:
                fhi *= 0.5
            side = 1
        if fx == 0.0:
            return x
    return hi


@numba.njit(cache=True)
def integrate(p, acc, fs, n_out, rtol, atol, out_acc):
    """Integrates from rest over n_out - 1 sample intervals; writes the absolute acceleration at
    each sample into out_acc (if its size is n_out); returns (accepted, rejected,
    stick_to_slip, slip_to_stick, sum of acc^2)."""
    m, c, sf, kv, kh, a, l0 = p[0], p[1], p[2], p[3], p[4], p[5], p[6]
    d = p[7]
    dt = 1.0 / fs
    write = out_acc.size == n_out
    u, v, w = 0.0, 0.0, 0.0
    mode = 0  # 0 stick, +1 / -1 slip
    sfrozen = 0.0
    t = 0.0
    i = 0  # current sample interval [i dt, (i + 1) dt]
    n_acc = n_out - 1
    qu = np.empty(4)
    qv = np.empty(4)
    y0 = np.empty(2)
    acc0 = -(c * v + _g(u - w, kv, kh, a, l0)) / m
    ssq = acc0 * acc0
    if write:
        out_acc[0] = acc0
    # Hairer-Norsett-Wanner starting step.
    a_lo = acc[0]
    k1u, k1v = v, _rhs(u, v, a_lo, mode, w, p)
    s0 = u / (atol + abs(u) * rtol)
    s1 = v / (atol + abs(v) * rtol)
    d0 = math.sqrt(0.5 * (s0 * s0 + s1 * s1))
    s0 = k1u / (atol + abs(u) * rtol)
    s1 = k1v / (atol + abs(v) * rtol)
    d1 = math.sqrt(0.5 * (s0 * s0 + s1 * s1))
    h0 = 1e-6 if (d0 < 1e-5 or d1 < 1e-5) else 0.01 * d0 / d1
    bh = acc[0] + (acc[1] - acc[0]) * h0 * fs
    f1u = v + h0 * k1v
    f1v = _rhs(u + h0 * k1u, v + h0 * k1v, bh, mode, w, p)
    s0 = (f1u - k1u) / (atol + abs(u) * rtol)
    s1 = (f1v - k1v) / (atol + abs(v) * rtol)
    d2 = math.sqrt(0.5 * (s0 * s0 + s1 * s1)) / h0
    if d1 <= 1e-15 and d2 <= 1e-15:
        h1 = max(h0 * 1e-3, 1e-6)
    else:
        h1 = (0.01 / max(d1, d2)) ** 0.2
    h = min(100.0 * h0, h1)
    err_prev = 1e-4
    last_rejected = False
    accepted = rejected = s2s = s2k = 0
    while i < n_acc:
        t_hi = (i + 1) * dt
        t_lo = i * dt
        a0 = acc[i]
        slope = (acc[i + 1] - a0) * fs
        hit = False
        hh = h
        if t + hh >= t_hi - 1e-12 * dt:
            hh = t_hi - t
            hit = True
        b1 = a0 + slope * (t - t_lo)
        k1u, k1v = v, _rhs(u, v, b1, mode, w, p)
        k2u = v + hh * A21 * k1v
        k2v = _rhs(u + hh * A21 * k1u, k2u, b1 + slope * C2 * hh, mode, w, p)
        k3u = v + hh * (A31 * k1v + A32 * k2v)
        k3v = _rhs(u + hh * (A31 * k1u + A32 * k2u), k3u, b1 + slope * C3 * hh, mode, w, p)
        k4u = v + hh * (A41 * k1v + A42 * k2v + A43 * k3v)
        k4v = _rhs(
            u + hh * (A41 * k1u + A42 * k2u + A43 * k3u), k4u, b1 + slope * C4 * hh, mode, w, p
        )
        k5u = v + hh * (A51 * k1v + A52 * k2v + A53 * k3v + A54 * k4v)
        k5v = _rhs(
            u + hh * (A51 * k1u + A52 * k2u + A53 * k3u + A54 * k4u),
            k5u,
            b1 + slope * C5 * hh,
            mode,
            w,
            p,
        )
        k6u = v + hh * (A61 * k1v + A62 * k2v + A63 * k3v + A64 * k4v + A65 * k5v)
        k6v = _rhs(
            u + hh * (A61 * k1u + A62 * k2u + A63 * k3u + A64 * k4u + A65 * k5u),
            k6u,
            b1 + slope * hh,
            mode,
            w,
            p,
        )
        u1 = u + hh * (B1 * k1u + B3 * k3u + B4 * k4u + B5 * k5u + B6 * k6u)
        v1 = v + hh * (B1 * k1v + B3 * k3v + B4 * k4v + B5 * k5v + B6 * k6v)
        k7u, k7v = v1, _rhs(u1, v1, b1 + slope * hh, mode, w, p)
        eu = hh * (E1 * k1u + E3 * k3u + E4 * k4u + E5 * k5u + E6 * k6u + E7 * k7u)
        ev = hh * (E1 * k1v + E3 * k3v + E4 * k4v + E5 * k5v + E6 * k6v + E7 * k7v)
        ru = eu / (atol + rtol * max(abs(u), abs(u1)))
        rv = ev / (atol + rtol * max(abs(v), abs(v1)))
        err = math.sqrt(0.5 * (ru * ru + rv * rv))
        if err > 1.0:
            fac = max(0.9 * err**-0.2, 0.2)
            h = hh * fac
            last_rejected = True
            rejected += 1
            continue
        # Event at the step end?
        kind = 0
        fe = 0.0
        if sf < math.inf:
            if mode == 0:
                gs = _g(u1 - w, kv, kh, a, l0)
                if gs - sf > 0.0:
                    kind, fe = 1, gs - sf
                elif -gs - sf > 0.0:
                    kind, fe = -1, -gs - sf
            elif mode * v1 < 0.0:
                kind, fe = 2 * mode, -mode * v1
        if kind != 0:
            for j in range(4):
                qu[j] = hh * (
                    P[0, j] * k1u
                    + P[2, j] * k3u
                    + P[3, j] * k4u
                    + P[4, j] * k5u
                    + P[5, j] * k6u
                    + P[6, j] * k7u
                )
                qv[j] = hh * (
                    P[0, j] * k1v
                    + P[2, j] * k3v
                    + P[3, j] * k4v
                    + P[4, j] * k5v
                    + P[5, j] * k6v
                    + P[6, j] * k7v
                )
            y0[0], y0[1] = u, v
            th = _locate(kind, y0, qu, qv, w, p, fe)
            te = t + th * hh
            ue = _dense(u, qu, th)
            ve = _dense(v, qv, th)
            accepted += 1
            hit = hit and th >= 1.0  # an event at the step end reaches the sample
            t, u, v = te, ue, ve
            be = a0 + slope * (t - t_lo)
            if mode == 0:
                sg = 1.0 if kind == 1 else -1.0
                if sg * v > 0.0:
                    mode = kind
                    sfrozen = sg * d
                    s2s += 1
                elif sg * (-be - sg * sf / m) > 0.0:
                    v = 0.0
                    mode = kind
                    sfrozen = sg * d
                    s2s += 1
            else:
                v = 0.0
                sig = float(mode)
                acc_st = -be - (sig * sf) / m
                if sig * acc_st <= 0.0:
                    w = u - sfrozen
                    mode = 0
                    s2k += 1
            if hit:
                t = t_hi
                i += 1
                f = _g(u - w, kv, kh, a, l0) if mode == 0 else mode * sf
                x2 = -(c * v + f) / m
                ssq += x2 * x2
                if write:
                    out_acc[i] = x2
            # Restart: keep the attempted step, forget the controller's history.
            h = hh
            err_prev = 1e-4
            last_rejected = False
            continue
        # Accept (PI controller).
        accepted += 1
        e = max(err, 1e-10)
        fac = 0.9 * err_prev**0.04 * e ** -(0.2 - 0.75 * 0.04)
        fac = min(max(fac, 0.2), 10.0)
        if last_rejected:
            fac = min(fac, 1.0)
        err_prev = max(e, 1e-4)
        last_rejected = False
        t, u, v = t + hh, u1, v1
        if not hit:
            h = hh * fac
        else:
            t = t_hi
            i += 1
            h = max(h, hh * fac)  # a step clipped to a sample does not shrink the next
            f = _g(u - w, kv, kh, a, l0) if mode == 0 else mode * sf
            x2 = -(c * v + f) / m
            ssq += x2 * x2
            if write:
                out_acc[i] = x2
    return accepted, rejected, s2s, s2k, ssq


@numba.njit(cache=True)
def stages_only(p, acc, fs, n_out, rtol, atol):
    """The floor of the method: per sample interval one Dormand-Prince 5(4) step of the stick
    equation (FSAL: six right-hand sides, each with the spring's square root and division) and
    its scaled error norm, and nothing else: no event test, no dense output, no controller, no
    output (the step is the sample interval, as in the runs above). Not an integrator of the
    isolator with friction (it never slips): it times what any Dormand-Prince engine of this
    model must do per step at least. Returns (the largest scaled error, sum of acc^2)."""
    m, c, kv, kh, a, l0 = p[0], p[1], p[3], p[4], p[5], p[6]
    hh = 1.0 / fs
    u, v, w = 0.0, 0.0, 0.0
    k1u, k1v = v, _rhs(u, v, acc[0], 0, w, p)
    err_max = 0.0
    ssq = 0.0
    for i in range(n_out - 1):
        b1 = acc[i]
        slope = (acc[i + 1] - b1) * fs
        k2u = v + hh * A21 * k1v
        k2v = _rhs(u + hh * A21 * k1u, k2u, b1 + slope * C2 * hh, 0, w, p)
        k3u = v + hh * (A31 * k1v + A32 * k2v)
        k3v = _rhs(u + hh * (A31 * k1u + A32 * k2u), k3u, b1 + slope * C3 * hh, 0, w, p)
        k4u = v + hh * (A41 * k1v + A42 * k2v + A43 * k3v)
        k4v = _rhs(u + hh * (A41 * k1u + A42 * k2u + A43 * k3u), k4u, b1 + slope * C4 * hh, 0, w, p)
        k5u = v + hh * (A51 * k1v + A52 * k2v + A53 * k3v + A54 * k4v)
        k5v = _rhs(
            u + hh * (A51 * k1u + A52 * k2u + A53 * k3u + A54 * k4u),
            k5u,
            b1 + slope * C5 * hh,
            0,
            w,
            p,
        )
        k6u = v + hh * (A61 * k1v + A62 * k2v + A63 * k3v + A64 * k4v + A65 * k5v)
        k6v = _rhs(
            u + hh * (A61 * k1u + A62 * k2u + A63 * k3u + A64 * k4u + A65 * k5u),
            k6u,
            b1 + slope * hh,
            0,
            w,
            p,
        )
        u1 = u + hh * (B1 * k1u + B3 * k3u + B4 * k4u + B5 * k5u + B6 * k6u)
        v1 = v + hh * (B1 * k1v + B3 * k3v + B4 * k4v + B5 * k5v + B6 * k6v)
        k7u, k7v = v1, _rhs(u1, v1, b1 + slope * hh, 0, w, p)
        eu = hh * (E1 * k1u + E3 * k3u + E4 * k4u + E5 * k5u + E6 * k6u + E7 * k7u)
        ev = hh * (E1 * k1v + E3 * k3v + E4 * k4v + E5 * k5v + E6 * k6v + E7 * k7v)
        ru = eu / (atol + rtol * max(abs(u), abs(u1)))
        rv = ev / (atol + rtol * max(abs(v), abs(v1)))
        err_max = max(err_max, math.sqrt(0.5 * (ru * ru + rv * rv)))
        u, v, k1u, k1v = u1, v1, k7u, k7v
        x2 = -(c * v + _g(u - w, kv, kh, a, l0)) / m
        ssq += x2 * x2
    return err_max, ssq


@numba.njit(cache=True)
def lower_order_floor(p, acc, fs, n_out, rtol, atol, pair, sub):
    """The largest scaled error of a cheaper embedded pair than Dormand-Prince 5(4) along the
    stick equation with ``sub`` equal steps per sample (the loop of ``stages_only``): pair 3 is
    Bogacki-Shampine 3(2) (FSAL, three right-hand sides per step), pair 4 the classical
    4th-order method with the 3rd-order estimate h (k4 - k5) / 6 from its FSAL stage (four per
    step). Above 1 the controller would reject the step, so the pair would need more steps per
    sample than one."""
    hh = 1.0 / fs / sub
    u, v, w = 0.0, 0.0, 0.0
    k1u, k1v = v, _rhs(u, v, acc[0], 0, w, p)
    err_max = 0.0
    for i in range(n_out - 1):
        b0 = acc[i]
        slope = (acc[i + 1] - b0) * fs
        for j in range(sub):
            b1 = b0 + slope * j * hh
            if pair == 3:
                k2u = v + 0.5 * hh * k1v
                k2v = _rhs(u + 0.5 * hh * k1u, k2u, b1 + slope * 0.5 * hh, 0, w, p)
                k3u = v + 0.75 * hh * k2v
                k3v = _rhs(u + 0.75 * hh * k2u, k3u, b1 + slope * 0.75 * hh, 0, w, p)
                u1 = u + hh * (2 / 9 * k1u + 1 / 3 * k2u + 4 / 9 * k3u)
                v1 = v + hh * (2 / 9 * k1v + 1 / 3 * k2v + 4 / 9 * k3v)
                k5u, k5v = v1, _rhs(u1, v1, b1 + slope * hh, 0, w, p)
                eu = hh * (-5 / 72 * k1u + 1 / 12 * k2u + 1 / 9 * k3u - 1 / 8 * k5u)
                ev = hh * (-5 / 72 * k1v + 1 / 12 * k2v + 1 / 9 * k3v - 1 / 8 * k5v)
            else:
                k2u = v + 0.5 * hh * k1v
                k2v = _rhs(u + 0.5 * hh * k1u, k2u, b1 + slope * 0.5 * hh, 0, w, p)
                k3u = v + 0.5 * hh * k2v
                k3v = _rhs(u + 0.5 * hh * k2u, k3u, b1 + slope * 0.5 * hh, 0, w, p)
                k4u = v + hh * k3v
                k4v = _rhs(u + hh * k3u, k4u, b1 + slope * hh, 0, w, p)
                u1 = u + hh * (k1u + 2.0 * k2u + 2.0 * k3u + k4u) / 6.0
                v1 = v + hh * (k1v + 2.0 * k2v + 2.0 * k3v + k4v) / 6.0
                k5u, k5v = v1, _rhs(u1, v1, b1 + slope * hh, 0, w, p)
                eu = hh * (k4u - k5u) / 6.0
                ev = hh * (k4v - k5v) / 6.0
            ru = eu / (atol + rtol * max(abs(u), abs(u1)))
            rv = ev / (atol + rtol * max(abs(v), abs(v1)))
            err_max = max(err_max, math.sqrt(0.5 * (ru * ru + rv * rv)))
            u, v, k1u, k1v = u1, v1, k5u, k5v
    return err_max


def random_base(duration: float = 100.0, fs: float = 5000.0, seed: int = 0) -> np.ndarray:
    """Band-limited (1-500 Hz) Gaussian base acceleration, one-sided PSD 0.1 g^2/Hz (as
    benches/bench_timedomain.py)."""
    rng = np.random.default_rng(seed)
    n = int(round(duration * fs)) + 1
    sos = signal.butter(4, [1.0, 500.0], btype="band", fs=fs, output="sos")
    x = signal.sosfilt(sos, rng.standard_normal(n + 5000))[5000:]
    return x / x.std() * math.sqrt(0.1 * G**2 * 499.0)


def params(iso: qf.Isolator) -> np.ndarray:
    return np.array(
        [iso.m, iso.c, iso.slip_force, iso.kv, iso.kh, iso.a, iso.L0, iso.slip_deflection]
    )


def numba_run(p, acc, fs, rtol, atol, write=True):
    out = np.empty(acc.size if write else 0)
    r = integrate(p, acc, fs, acc.size, rtol, atol, out)
    return out, r


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--duration", type=float, default=100.0)
    args = ap.parse_args()
    print(f"cpus: {os.cpu_count()}, load average: {os.getloadavg()}, numba {numba.__version__}")
    iso = qf.Isolator.paper()
    fs, rtol, atol = 5000.0, 1e-8, 1e-12
    recs = [random_base(args.duration, fs, seed) for seed in range(4)]
    acc = recs[0]
    te = (acc.size - 1) / fs
    exc = qf.sampled_base(acc, fs)
    p = params(iso)

    # --- correctness check against qzsfric on the same record --------------------------------
    t0 = time.perf_counter()
    out, (n_acc, n_rej, s2s, s2k, _) = numba_run(p, acc, fs, rtol, atol)
    print(f"numba compile + first run: {time.perf_counter() - t0:.2f} s")
    tr = qf.simulate(iso, exc, t_end=te, rtol=rtol, atol=atol)
    st = tr.stats
    rms_q = float(np.sqrt(np.mean(tr.acc**2)))
    rms_n = float(np.sqrt(np.mean(out**2)))
    print(
        f"RMS acc: qzsfric {rms_q:.12g}, numba {rms_n:.12g}, rel diff {abs(rms_n / rms_q - 1):.1e}"
    )
    print(
        f"steps accepted/rejected: qzsfric {st['accepted']}/{st['rejected']}, "
        f"numba {n_acc}/{n_rej}; stick->slip {st['stick_to_slip']} vs {s2s}, "
        f"slip->stick {st['slip_to_stick']} vs {s2k}"
    )
    ok = (
        tr.acc.size == out.size
        and abs(rms_n / rms_q - 1) <= 1e-7
        and abs(s2s - st["stick_to_slip"]) <= 0.005 * st["stick_to_slip"] + 1
        and abs(s2k - st["slip_to_stick"]) <= 0.005 * st["slip_to_stick"] + 1
        and abs(n_acc - st["accepted"]) <= 0.01 * st["accepted"]
    )
    if not ok:
        sys.exit("FAILED: the numba engine does not reproduce qzsfric on this record")
    print("check passed: same record, same events, same RMS to 1e-7")
    err_max, _ = stages_only(p, acc, fs, acc.size, rtol, atol)
    print(f"floor loop (stick only, one step per sample): largest scaled error {err_max:.2g}")
    # Fewer stages per sample? The cheaper pairs at the same tolerances need several steps
    # per sample, so more right-hand sides per sample than Dormand-Prince's six.
    for pair, name in ((3, "Bogacki-Shampine 3(2)"), (4, "classical RK4 with 3rd-order estimate")):
        errs = [lower_order_floor(p, acc, fs, acc.size, rtol, atol, pair, sub) for sub in (1, 2, 4)]
        print(
            f"{name}: largest scaled error at 1 / 2 / 4 steps per sample: "
            + " / ".join(f"{e:.3g}" for e in errs)
        )

    # --- timings, alternated --------------------------------------------------------------------
    excs = [qf.sampled_base(r, fs) for r in recs]
    cases = {
        "numba, 5 kHz output": lambda: numba_run(p, acc, fs, rtol, atol),
        "numba, RMS only": lambda: numba_run(p, acc, fs, rtol, atol, write=False),
        "numba, DOPRI5 stages only (floor)": lambda: stages_only(p, acc, fs, acc.size, rtol, atol),
        "qf.simulate, 5 kHz output": lambda: qf.simulate(iso, exc, t_end=te, rtol=rtol, atol=atol),
        "qf.simulate, summary": lambda: qf.simulate(
            iso, exc, t_end=te, rtol=rtol, atol=atol, summary=True
        ),
        "qf.simulate_many x4 (1 thread), per run": lambda: qf.simulate_many(
            iso, excs, t_end=te, rtol=rtol, atol=atol, summary=True, threads=1
        ),
    }
    per = {"qf.simulate_many x4 (1 thread), per run": 4}
    times: dict[str, list[float]] = {k: [] for k in cases}
    for _ in range(args.repeat):
        for k, f in cases.items():
            t0 = time.perf_counter()
            f()
            times[k].append((time.perf_counter() - t0) / per.get(k, 1))
    base = statistics.median(times["numba, 5 kHz output"])
    print(f"\n{args.duration:g} s at 5 kHz, Table 1, 10 N; medians of {args.repeat}, alternated")
    print(f"{'case':44s} {'median':>9s} {'min':>9s} {'max':>9s} {'/ numba':>8s}")
    for k, ts in times.items():
        md = statistics.median(ts)
        print(
            f"{k:44s} {md * 1e3:7.1f}ms {min(ts) * 1e3:7.1f}ms {max(ts) * 1e3:7.1f}ms "
            f"{md / base:8.2f}"
        )
    print(f"load average after: {os.getloadavg()}")


if __name__ == "__main__":
    main()
