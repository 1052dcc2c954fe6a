"""Differential test: qf.simulate against a separately written event-located integrator.

The reference (tests/_eventint.py) is scipy solve_ivp (DOP853, rtol 1e-12) per mode with
terminal stick/slip events, restarted at every event and at every sample of a sampled base; it
shares no code with qzsfric. Isolators are drawn from a seeded generator over a wide range
(mass, stiffnesses, geometry including QZS and softening-hardening springs, damping), the slip
force is set to a random fraction of the frictionless run's peak spring force so that every
run sticks and slips, and both harmonic and sampled (first-order hold) bases are used. Compared
at the output samples: u, v, w, force and the slipping flag; the switching events (count, times,
states, modes); and the sample grid (len(t) and t[-1] for t_end a multiple of 1/fs_out).
"""

from __future__ import annotations

import math

import _eventint
import numpy as np
import pytest
import qzsfric as qf
from scipy import signal


def _random_case(seed, kind):
    rng = np.random.default_rng(seed)
    m = 10 ** rng.uniform(-0.5, 0.7)
    fn = 10 ** rng.uniform(0.7, 1.5)  # Hz, of kv alone
    kv = m * (2 * math.pi * fn) ** 2
    kh = kv * rng.uniform(0.0, 1.5)
    a = 10 ** rng.uniform(-1.7, -0.8)
    # monotone spring: L0 / a < 1 + kv / kh (QZS at equality); from 0.3 a up to just below
    dmax = 1 + kv / kh if kh > 0 else 3.0
    L0 = a * rng.uniform(0.3, 0.98) * dmax
    zeta = 10 ** rng.uniform(-2.3, -1.3)
    iso = qf.Isolator(m=m, kv=kv, kh=kh, a=a, L0=L0, slip_force=math.inf, zeta=zeta)
    fs_out = 2000.0
    if kind == "harmonic":
        om = 2 * math.pi * fn * rng.uniform(0.3, 1.5)
        Z = a * 10 ** rng.uniform(-1.5, -0.5)
        exc = qf.harmonic_base(Z, om)

        def zdd(t):
            return -Z * om * om * math.sin(om * t)

        breaks = ()
        t_end = int(rng.integers(600, 1200)) / fs_out
    else:
        fs = 1000.0
        n = int(rng.integers(300, 500))
        b, aa = signal.butter(2, [2.0, 0.4 * fs], btype="band", fs=fs)
        acc = signal.lfilter(b, aa, rng.standard_normal(n + 1))
        acc *= (2 * math.pi * fn) ** 2 * a * 10 ** rng.uniform(-1.5, -0.5) / np.abs(acc).max()
        exc = qf.sampled_base(acc, fs)
        ts = np.arange(acc.size) / fs

        def zdd(t):
            return float(np.interp(t, ts, acc))

        breaks = tuple(ts[1:-1])
        t_end = n / fs
        fs_out = [None, fs, 3 * fs][(seed // 3) % 3]
    free = qf.simulate(iso, exc, t_end, fs_out=fs_out)
    sf = float(np.abs(free.force).max()) * rng.uniform(0.2, 0.7)
    iso = iso.replace(slip_force=sf)
    return iso, exc, zdd, breaks, t_end, fs_out


def exc_z(exc, t):
    """Base displacement z(t): Z sin(omega t), or the double integral of the first-order hold
    (exact: piecewise cubic) from z(0) = z'(0) = 0."""
    if isinstance(exc, qf.HarmonicBase):
        return exc.Z * np.sin(exc.omega * t)
    acc, h = exc.acc, 1.0 / exc.fs
    # per interval: v1 = v0 + h (a0 + a1)/2, z1 = z0 + h v0 + h^2 (2 a0 + a1)/6
    v = np.concatenate([[0.0], np.cumsum(h * (acc[:-1] + acc[1:]) / 2)])
    z = np.concatenate([[0.0], np.cumsum(h * v[:-1] + h * h * (2 * acc[:-1] + acc[1:]) / 6)])
    k = np.minimum((t / h).astype(int), acc.size - 2)
    tau = t - k * h
    a0, a1 = acc[k], acc[k + 1]
    return z[k] + v[k] * tau + a0 * tau**2 / 2 + (a1 - a0) / h * tau**3 / 6


CASES = [("harmonic", s) for s in range(11, 19)] + [("sampled", s) for s in range(21, 27)]


@pytest.mark.parametrize("kind,seed", CASES, ids=[f"{k}{s}" for k, s in CASES])
def test_simulate_matches_the_separate_event_integrator(kind, seed):
    iso, exc, zdd, breaks, t_end, fs_out = _random_case(seed, kind)
    method = ["auto", "dopri5", "dop853"][seed % 3]
    tr = qf.simulate(
        iso, exc, t_end, fs_out=fs_out, rtol=1e-11, atol=1e-15, log_events=True, method=method
    )
    # The sample grid: t_end is a whole number of output intervals, so both ends are samples.
    fo = fs_out if fs_out is not None else exc.fs
    n = round(t_end * fo)
    assert abs(n - t_end * fo) < 1e-9
    assert len(tr.t) == n + 1, (len(tr.t), n + 1)
    assert tr.t[0] == 0.0 and tr.t[-1] == pytest.approx(t_end, rel=1e-15, abs=0)
    np.testing.assert_allclose(tr.t, np.arange(n + 1) / fo, rtol=1e-15, atol=1e-15)
    ref, events = _eventint.simulate(iso, zdd, t_end, tr.t, breaks=breaks, rtol=1e-12, atol=1e-16)
    ev = tr.events
    sw = ev["from_mode"] != ev["to_mode"]
    assert len(events) >= 4, "the case must stick and slip"
    r = np.array(events)
    assert sw.sum() == len(events), (sw.sum(), len(events))
    np.testing.assert_array_equal(ev["to_mode"][sw], r[:, 2].astype(int))
    # Event times: both integrators at rtol <= 1e-11; measured <= 1.9e-12 of t_end over the
    # 14 cases (about 110 events), asserted 2e-11.
    np.testing.assert_allclose(ev["t"][sw], r[:, 0], rtol=0, atol=2e-11 * t_end)
    umax = np.abs(ref["u"]).max()
    vmax = np.abs(ref["v"]).max()
    print(
        f"{kind}{seed} {method}: {len(events)} events, {len(tr.t)} samples; max diff "
        f"t_ev {np.abs(ev['t'][sw] - r[:, 0]).max() / t_end:.1e} t_end, "
        f"u {np.abs(tr.u - ref['u']).max() / umax:.1e}, "
        f"v {np.abs(tr.v - ref['v']).max() / vmax:.1e}, "
        f"w {np.abs(tr.w - ref['w']).max() / umax:.1e}, "
        f"F {np.abs(tr.force - ref['force']).max() / iso.slip_force:.1e}"
    )
    # States at the samples: measured <= 5.6e-11 of max|u| (u, w) and max|v| (v), asserted
    # 5e-10; the force <= 2.7e-10 of the slip force (the stiff spring amplifies u's error),
    # asserted 1e-9.
    np.testing.assert_allclose(ev["u"][sw], r[:, 1], rtol=0, atol=5e-10 * umax)
    np.testing.assert_allclose(tr.u, ref["u"], rtol=0, atol=5e-10 * umax)
    np.testing.assert_allclose(tr.v, ref["v"], rtol=0, atol=5e-10 * vmax)
    np.testing.assert_allclose(tr.w, ref["w"], rtol=0, atol=5e-10 * umax)
    np.testing.assert_allclose(tr.force, ref["force"], rtol=0, atol=1e-9 * iso.slip_force)
    # The slipping flag agrees except at a sample within 1e-9 s of an event.
    near = np.min(np.abs(tr.t[:, None] - r[None, :, 0]), axis=1) < 1e-9
    assert not np.any((tr.slipping != ref["slipping"]) & ~near)
    # The absolute motion and acceleration from the reference's states.
    acc_ref = -(iso.c * ref["v"] + ref["force"]) / iso.m
    np.testing.assert_allclose(tr.acc, acc_ref, rtol=0, atol=1e-9 * np.abs(acc_ref).max())
    np.testing.assert_allclose(tr.x - tr.u, exc_z(exc, tr.t), rtol=0, atol=1e-15 + 1e-14 * umax)
