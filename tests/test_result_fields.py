"""Every public result field a user reads is what its docstring says, to well under 1 %.

The values themselves are validated elsewhere against independent computations (closed forms,
mpmath, a separately written integrator: see the other test files); here each field that is
DERIVED from those (or is a quantity no other test pins down) is recomputed from its definition
with independent code, so that a 1 % error in any one field fails.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import qzsfric as qf
from qzsfric.mhb import mhb_residual

ISO = qf.Isolator.paper()
WN = ISO.omega_n
WINDOW = (0.02 * WN, 0.6 * WN)
Z = 0.055 * ISO.a


@pytest.fixture(scope="module")
def frf1():
    return qf.frf(ISO, Z, omega=WINDOW)


@pytest.fixture(scope="module")
def frf7():
    return qf.frf(ISO, Z, omega=WINDOW, harmonics=7)


def test_isolator_derived_properties_from_their_formulas():
    iso = qf.Isolator(m=2.5, kv=3.1e4, kh=1.7e4, a=0.05, L0=0.09, slip_force=7.0, zeta=0.03)
    assert iso.omega_n == pytest.approx(math.sqrt(3.1e4 / 2.5), rel=1e-15)
    assert iso.f_n == pytest.approx(math.sqrt(3.1e4 / 2.5) / (2 * math.pi), rel=1e-15)
    assert iso.c == pytest.approx(2 * 0.03 * math.sqrt(3.1e4 * 2.5), rel=1e-15)
    assert iso.delta == pytest.approx(0.09 / 0.05, rel=1e-15)
    assert iso.gamma == pytest.approx(1.7e4 / 3.1e4, rel=1e-15)
    assert iso.k0 == pytest.approx(3.1e4 + 1.7e4 * (1 - 0.09 / 0.05), rel=1e-14)
    # the spring at s = 0.02 m and its slope, in closed form
    s = 0.02
    r = math.hypot(s, 0.05)
    assert iso.spring_force(s) == pytest.approx((3.1e4 + 1.7e4 * (1 - 0.09 / r)) * s, rel=1e-14)
    k = 3.1e4 + 1.7e4 * (1 - 0.09 * 0.05**2 / r**3)
    assert iso.stiffness(s) == pytest.approx(k, rel=1e-13)
    d = iso.slip_deflection
    assert iso.spring_force(d) == pytest.approx(7.0, rel=1e-15)


def test_frf_per_point_fields_from_the_coordinates(frf1):
    r = frf1
    X = np.hypot(r.Xs, r.Xc)
    U = np.hypot(r.Xs - r.Z, r.Xc)
    np.testing.assert_allclose(r.X, X, rtol=1e-15)
    np.testing.assert_allclose(r.U, U, rtol=1e-14)
    np.testing.assert_allclose(r.T_abs, X / r.Z, rtol=1e-15)
    np.testing.assert_allclose(r.T_rel, U / r.Z, rtol=1e-14)
    np.testing.assert_allclose(r.Omega, r.omega / WN, rtol=1e-15)
    # stuck exactly where U <= d (the element's definition), kinks at U = d
    d = ISO.slip_deflection
    np.testing.assert_array_equal(
        r.stuck[np.abs(U / d - 1) > 1e-9], (U <= d)[np.abs(U / d - 1) > 1e-9]
    )
    df = r.to_dataframe()
    for col in ("omega", "Omega", "Xs", "Xc", "U", "T_abs", "T_rel", "stable", "stuck"):
        np.testing.assert_array_equal(df[col].to_numpy(), np.asarray(getattr(r, col)), col)


def test_frf_summaries_are_those_of_the_special_points(frf1):
    r = frf1
    sp = {k: [s for s in r.special if s.kind == k] for k in {s.kind for s in r.special}}
    assert r.jump_down == [s.omega for s in sp["fold_jump_down"]]
    assert r.jump_up == [s.omega for s in sp["fold_jump_up"]]
    assert sorted(r.folds) == sorted(r.jump_down + r.jump_up)
    (on,), (end,) = sp["slip_onset"], sp["slip_end"]
    assert r.slip_ranges == [(on.omega, end.omega)]
    # slip_extents: the stretch's lowest and highest omega, folds inside it included
    inside = [
        s.omega
        for s in sp["fold_jump_down"] + sp["fold_jump_up"]
        if on.index <= s.index <= end.index
    ]
    assert r.slip_extents == [
        (min([on.omega, end.omega] + inside), max([on.omega, end.omega] + inside))
    ]
    pk = r.peak("abs")
    best = max(
        (s for s in sp["peak_T_abs"] if WINDOW[0] <= s.omega <= WINDOW[1]), key=lambda s: s.T_abs
    )
    assert pk == best
    # ... and it is the highest point of the branch in the window (the refined point is kept on
    # the branch: measured equal)
    assert pk.T_abs == pytest.approx(r.T_abs[r.in_window].max(), rel=1e-12)


def test_mhb_fields_from_their_definitions(frf7):
    r = frf7
    c = r.coefficients
    # the first-harmonic coordinates are the order-1 coefficients (odd set: a_1, b_1 first)
    np.testing.assert_allclose(r.Xs, c[:, 0], rtol=1e-15)
    np.testing.assert_allclose(r.Xc, c[:, 1], rtol=1e-15)
    np.testing.assert_allclose(r.T_abs, np.hypot(c[:, 0], c[:, 1]) / Z, rtol=1e-14)
    amps = r.harmonic_amplitudes()
    np.testing.assert_allclose(amps, np.hypot(c[:, 0::2], c[:, 1::2]), rtol=1e-15)
    assert amps.shape == (len(r.omega), 4) and r.orders == [1, 3, 5, 7]
    for i in np.linspace(0, len(r.omega) - 1, 9).astype(int):
        # half peak-to-peak of the harmonic sum, on 20480 samples (sampling error of the
        # extremes ~ (7 pi / 20480)^2 / 2 ~ 6e-7 relative at most), asserted 1e-6
        th = 2 * np.pi * np.arange(20480) / 20480
        x = sum(
            c[i, 2 * j] * np.sin(k * th) + c[i, 2 * j + 1] * np.cos(k * th)
            for j, k in enumerate(r.orders)
        )
        u = x - Z * np.sin(th)
        assert r.T_abs_pp[i] == pytest.approx(0.5 * np.ptp(x) / Z, rel=1e-6)
        assert r.T_rel_pp[i] == pytest.approx(0.5 * np.ptp(u) / Z, rel=1e-6)
        th2, x2, u2 = r.time_signal(i, 64)
        np.testing.assert_allclose(th2, th[::320], rtol=1e-15)
        np.testing.assert_allclose(x2, x[::320], rtol=0, atol=1e-14 * np.abs(x).max())
        np.testing.assert_allclose(u2, u[::320], rtol=0, atol=1e-14 * np.abs(u).max())
        # aft_error: max |residual| with twice the samples, over kv Z
        R, _, _ = mhb_residual(ISO, Z, c[i], r.omega[i], 7, samples=2 * r.samples)
        assert r.aft_error[i] == pytest.approx(np.abs(R).max() / (ISO.kv * Z), rel=1e-9, abs=1e-16)
    df = r.to_dataframe()
    np.testing.assert_array_equal(df["aft_error"], r.aft_error)
    np.testing.assert_array_equal(df["T_abs_pp"], r.T_abs_pp)


def test_harmonic_convergence_fields():
    hc = qf.harmonic_convergence(ISO, Z, WINDOW, harmonics=[1, 3])
    assert hc.harmonics == [1, 3]
    for i, f in enumerate(hc.frfs):
        pk = f.peak("abs")
        assert hc.peak_omega[i] == pk.omega and hc.peak_T_abs[i] == pk.T_abs
        assert hc.jump_down[i] == f.jump_down and hc.jump_up[i] == f.jump_up
    # relative_change: max of the peak's and the first jump-down fold's change against the
    # last H
    rc = hc.relative_change()
    want0 = max(
        abs(hc.peak_omega[0] / hc.peak_omega[1] - 1),
        abs(hc.jump_down[0][0] / hc.jump_down[1][0] - 1),
    )
    assert rc[0] == pytest.approx(want0, rel=1e-12) and rc[1] == 0.0
    assert rc[0] > 1e-3  # a real change (H = 1 -> 3 moves the fold by ~0.8 %)


def _slip_time(tr, t0, t1):
    """Time spent slipping in [t0, t1] from the logged switching events (whose times match a
    separately written integrator to 1e-12, test_differential)."""
    ev = tr.events
    sw = ev["from_mode"] != ev["to_mode"]
    times = np.concatenate([[0.0], ev["t"][sw], [t1]])
    modes = np.concatenate([[0], ev["to_mode"][sw]])  # from rest: stuck
    total = 0.0
    for a, b, mode in zip(times[:-1], times[1:], modes, strict=True):
        if mode != 0:
            total += max(0.0, min(b, t1) - max(a, t0))
    return total


@pytest.fixture(scope="module")
def noisy_run():
    rng = np.random.default_rng(8)
    exc = qf.sampled_base(100.0 * rng.standard_normal(4001), 2000.0)
    return exc, qf.simulate(ISO, exc, 2.0, log_events=True)


def test_summary_fields_against_the_samples(noisy_run):
    # Every Summary statistic from the samples of the same run (the samples themselves are
    # validated in test_differential).
    exc, tr = noisy_run
    s = qf.simulate(ISO, exc, 2.0, summary=True, t_stat=0.5)
    k = tr.t >= 0.5 - 1e-12
    assert s.n == k.sum()
    assert s.mean_acc == pytest.approx(tr.acc[k].mean(), rel=1e-9)
    assert s.rms_acc == pytest.approx(np.sqrt(np.mean(tr.acc[k] ** 2)), rel=1e-12)
    assert s.mean_u == pytest.approx(tr.u[k].mean(), rel=1e-9)
    assert s.rms_u == pytest.approx(np.sqrt(np.mean(tr.u[k] ** 2)), rel=1e-12)
    assert s.max_abs_u == pytest.approx(np.abs(tr.u[k]).max(), rel=1e-14)
    assert s.max_abs_x == pytest.approx(np.abs(tr.x[k]).max(), rel=1e-14)
    assert s.max_abs_force == pytest.approx(np.abs(tr.force[k]).max(), rel=1e-14)


def test_summary_slip_fraction_is_the_time_spent_slipping(noisy_run):
    exc, tr = noisy_run
    s = qf.simulate(ISO, exc, 2.0, summary=True)
    frac = _slip_time(tr, 0.0, 2.0) / 2.0
    assert 0.2 < frac < 0.8
    # continuous slip time from the event times: measured equal to 1e-15
    assert s.slip_fraction == pytest.approx(frac, rel=1e-9)
    # and the fraction of slipping samples is that to the sampling resolution (1/2000 s per
    # sample, 12 slip phases: measured 1.2e-3 relative)
    assert tr.slipping.mean() == pytest.approx(frac, rel=1e-2)


def test_summary_slip_fraction_follows_t_stat(noisy_run):
    """Like the means and RMS values (and monte_carlo's slip_fraction after its transient), the
    slip fraction of a Summary with t_stat > 0 is that of [t_stat, t_end].

    Fails on the library as of this test: Summary.slip_fraction is the slip time of the whole
    run over t_end whatever t_stat (0.342 here against 0.367 in [0.5 s, 2 s])."""
    exc, tr = noisy_run
    s = qf.simulate(ISO, exc, 2.0, summary=True, t_stat=0.5)
    frac = _slip_time(tr, 0.5, 2.0) / 1.5
    assert s.slip_fraction == pytest.approx(frac, rel=1e-9), (s.slip_fraction, frac)


def test_summary_first_harmonics_are_the_exact_linear_response():
    lin = ISO.linear()
    om, Zh = 300.0, 0.004
    s = qf.simulate(lin, qf.harmonic_base(Zh, om), 60.0, rtol=1e-11, atol=1e-15, summary=True)
    den = lin.kv - lin.m * om**2 + 1j * lin.c * om
    U = lin.m * om**2 * Zh / den
    X = Zh * (lin.kv + 1j * lin.c * om) / den
    # transient decayed by exp(-121); at rtol 1e-11 measured 2.6e-12 (u1), 1.1e-11 (x1)
    assert s.u1 == pytest.approx(abs(U), rel=1e-8)
    assert s.x1 == pytest.approx(abs(X), rel=1e-8)


def test_floquet_exponents_of_the_linear_isolator_are_exact():
    """m u'' + c u' + k u = 0 perturbed: lambda = -c/2m +- i omega_d, defined modulo i omega (the
    Floquet exponents of a periodic orbit). Measured 1.5e-15 relative (real part) and 1.4e-15 of
    omega_n (imaginary part, after reduction modulo omega); asserted 1e-12."""
    lin = ISO.linear()
    r = qf.frf(lin, 1e-3, omega=(0.1 * WN, 3.0 * WN))
    wd = WN * math.sqrt(1 - lin.zeta**2)
    om = r.omega[:, None]

    def wrap(x):
        return ((x + om / 2) % om) - om / 2

    np.testing.assert_allclose(r.floquet.real, -lin.c / (2 * lin.m), rtol=1e-12)
    dist = np.minimum(np.abs(wrap(r.floquet.imag - wd)), np.abs(wrap(r.floquet.imag + wd)))
    assert dist.max() < 1e-12 * WN
    assert not r.marginal.any() and not r.kink.any() and r.stable.all()
