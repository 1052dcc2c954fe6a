"""Tests written to kill the meaningful survivors of the mutation run (tools/mutation.sh;
docs/development/mutation.md lists every survivor and which test here kills it).

Each test checks a user-facing number against an independent computation (a closed form in
mpmath, scipy, a brute-force evaluation) at a tolerance far below the 1 % / sign / off-by-one
change a mutant makes, with the measured error and the margin stated next to the assertion.
The paper's isolator has kv = kh and L0 = 2 a, which hides swapped or dropped parameters, so
most tests use a deliberately asymmetric isolator.
"""

import hashlib
import json
import math

import mpmath as mp
import numpy as np
import pytest
import qzsfric as qf
from scipy import signal

mp.mp.dps = 30

# No two parameters equal, no ratio a small integer: a swapped or dropped factor shows.
ODD = qf.Isolator(m=2.5, kv=3.0e4, kh=1.2e4, a=0.07, L0=0.13, slip_force=7.0, zeta=0.02)


def test_derived_quantities_of_an_asymmetric_isolator_match_closed_forms():
    m, kv, kh, a, L0, zeta = (mp.mpf(repr(v)) for v in (2.5, 3.0e4, 1.2e4, 0.07, 0.13, 0.02))
    # Closed forms (double rounding of a product/quotient/sqrt chain: a few ulp; 1e-14 is
    # 45 ulp of margin and 1e12 times below a 1 % mutant).
    assert ODD.c == pytest.approx(float(2 * zeta * mp.sqrt(kv * m)), rel=1e-14)
    assert ODD.omega_n == pytest.approx(float(mp.sqrt(kv / m)), rel=1e-14)
    assert ODD.f_n == pytest.approx(float(mp.sqrt(kv / m) / (2 * mp.pi)), rel=1e-14)
    assert ODD.delta == pytest.approx(float(L0 / a), rel=1e-14)
    assert ODD.gamma == pytest.approx(float(kh / kv), rel=1e-14)
    # k0 = kv + kh (1 - L0/a) = 3e4 - 1.2e4 * 6/7 = 19714.28...: cancellation-free here.
    assert ODD.k0 == pytest.approx(float(kv + kh * (1 - L0 / a)), rel=1e-14)
    assert not ODD.is_bistable


def _mc_reference(iso, S0, band, duration, fs, seed, runs, transient, nperseg):
    """Each run rebuilt independently: the same white-noise record through qf.simulate sampled
    at fs, statistics over the samples at t >= transient, the PSD by scipy.signal.welch."""
    out = []
    for i in range(runs):
        exc = qf.white_noise(S0, band, duration, fs, seed=seed, run=i)
        tr = qf.simulate(iso, exc, t_end=(exc.acc.size - 1) / fs, fs_out=fs)
        sel = tr.t >= transient - 1e-12
        acc, u = tr.acc[sel], tr.u[sel]
        _, S = signal.welch(acc, fs, "hann", nperseg, nperseg // 2)
        out.append(
            dict(
                psd=S,
                rms=math.sqrt(float(np.mean(acc**2))),
                mean_acc=float(np.mean(acc)),
                rms_u=math.sqrt(float(np.mean(u**2))),
                max_abs_u=float(np.max(np.abs(u))),
                slip_fraction=float(np.mean(tr.slipping[sel])),
                events=tr.stats["events"],
            )
        )
    return out


@pytest.mark.parametrize("transient", [0.0, 0.5])
def test_monte_carlo_statistics_match_runs_rebuilt_with_simulate_and_scipy(transient):
    S0, band, duration, fs, seed, runs, nps = (
        qf.g2_per_hz(0.1),
        (1.0, 400.0),
        1.5,
        2000.0,
        7,
        3,
        256,
    )
    mc = qf.monte_carlo(
        ODD, runs, S0, band=band, duration=duration, fs=fs, seed=seed, transient=transient,
        nperseg=nps, progress=False, threads=1,
    )  # fmt: skip
    ref = _mc_reference(ODD, S0, band, duration, fs, seed, runs, transient, nps)
    assert mc.status == "complete" and list(mc.runs) == [0, 1, 2] and mc.n_runs == runs
    np.testing.assert_allclose(mc.f, np.arange(nps // 2 + 1) * fs / nps, rtol=1e-15)
    # Same samples, same arithmetic up to summation order: measured differences <= 6e-16
    # relative (PSD 3e-16 of its peak); 1e-12 leaves three decades of margin and is ten
    # orders below a 1 % mutant.
    psd = np.array([r["psd"] for r in ref])
    peak = psd.max()
    np.testing.assert_allclose(mc.psd_runs, psd, rtol=0, atol=1e-12 * peak)
    np.testing.assert_allclose(mc.psd_mean, psd.mean(axis=0), rtol=0, atol=1e-12 * peak)
    # sample standard deviation over runs (ddof = 1), as documented
    std = np.sqrt(((psd - psd.mean(axis=0)) ** 2).sum(axis=0) / (runs - 1))
    np.testing.assert_allclose(mc.psd_std, std, rtol=0, atol=1e-11 * peak)
    rms = np.array([r["rms"] for r in ref])
    np.testing.assert_allclose(mc.rms, rms, rtol=1e-12)
    assert mc.rms_mean == pytest.approx(float(mp.fsum(rms)) / runs, rel=1e-12)
    mean = float(mp.fsum(rms)) / runs
    # the std (0.3 of a mean of 3.9) amplifies the 1e-12 of the RMS values ~13 times: 1e-9
    assert mc.rms_std == pytest.approx(
        math.sqrt(float(mp.fsum((r - mean) ** 2 for r in rms)) / (runs - 1)), rel=1e-9
    )
    for name in ("mean_acc", "rms_u", "max_abs_u", "slip_fraction"):
        want = np.array([r[name] for r in ref])
        # mean_acc is a difference of nearly cancelling sums: absolute 1e-12 of the RMS
        np.testing.assert_allclose(getattr(mc, name), want, rtol=1e-12, atol=1e-12 * rms.max())
    if transient == 0.0:
        # Stick/slip switches per simulated second. (With a transient the campaign divides
        # the events of the whole run by duration - transient: see the mutation-testing notes.)
        events = np.array([r["events"] for r in ref], dtype=float)
        np.testing.assert_allclose(mc.event_rate, events / duration, rtol=1e-15)
        assert events.min() > 50  # the element really switches in these runs
    df = mc.to_dataframe()
    np.testing.assert_array_equal(df["rms_acc"], mc.rms)
    np.testing.assert_array_equal(df["max_abs_u"], mc.max_abs_u)
    np.testing.assert_array_equal(df["run"], [0, 1, 2])


# -- stability ------------------------------------------------------------------------------
def test_hill_quartic_is_the_determinant_of_the_hill_matrix():
    """det(lambda^2 m I + lambda (c I + 2 m omega S) + J), S = [[0, -1], [1, 0]]: the
    perturbation e^(lambda t)(p sin + q cos) of the harmonic-balance solution, evaluated as a
    2x2 determinant in mpmath at five lambdas (a quartic is fixed by five values)."""
    from qzsfric.stability import hill_quartic

    omega = 37.0
    J = [[-1.3e4, 2.1e3], [-4.7e3, 9.0e3]]  # no symmetry, no zero entry
    coef = hill_quartic(ODD, omega, J)
    m, c, w = mp.mpf(ODD.m), mp.mpf(ODD.c), mp.mpf(omega)
    for lam in (mp.mpf(-3), mp.mpf("0.5"), mp.mpf(7), mp.mpc(2, 40), mp.mpc(-1, -90)):
        A = lam * lam * m + lam * c
        M = mp.matrix(
            [[A + J[0][0], -2 * m * w * lam + J[0][1]], [2 * m * w * lam + J[1][0], A + J[1][1]]]
        )
        want = mp.det(M)
        got = mp.polyval([mp.mpf(float(x)) for x in coef], lam)
        # coefficients are exact to rounding (~1e-16 relative); the terms of the sum reach
        # ~|lam|^4 m^2 + ... so compare against the sum of term magnitudes
        scale = sum(abs(mp.mpf(float(x))) * abs(lam) ** (4 - k) for k, x in enumerate(coef))
        assert abs(got - want) <= 1e-13 * scale


# -- time domain helpers -------------------------------------------------------------------
def test_harmonic_and_sampled_base_closed_forms():
    exc = qf.harmonic_base(0.003, 41.0)
    assert exc.period == pytest.approx(float(2 * mp.pi / 41), rel=1e-15)
    t = [0.0, 0.013, 0.1, 1.7]
    want = [float(-mp.mpf("0.003") * 41**2 * mp.sin(41 * mp.mpf(x))) for x in t]
    np.testing.assert_allclose(exc.acc_at(t), want, rtol=1e-13, atol=1e-15)
    sb = qf.sampled_base(np.arange(9.0), 400.0)
    assert sb.duration == pytest.approx(8 / 400.0, rel=1e-15)  # time of the LAST sample
    np.testing.assert_allclose(sb.t, np.arange(9) / 400.0, rtol=1e-15)


def test_paper_omegas_brute_force():
    om = qf.paper_omegas()
    up = [3.0 + 0.1 * k for k in range(471)]  # 3.0, 3.1, ..., 50.0
    want = up + up[-2::-1]
    assert om.size == 941 == len(want)
    np.testing.assert_allclose(om, want, rtol=1e-13)
    # a step that does not divide the range: never beyond w_max
    np.testing.assert_allclose(
        qf.paper_omegas(2.0, 2.95, 0.3), [2.0, 2.3, 2.6, 2.9, 2.6, 2.3, 2.0], rtol=1e-14
    )


def _linear_H(iso, w):
    """Closed-form first-harmonic transmissibilities of the linear isolator: |X/Z| and |U/Z|."""
    k, c, m = iso.kv, iso.c, iso.m
    den = complex(k - m * w * w, c * w)
    return abs(complex(k, c * w) / den), abs(m * w * w / den)


def test_stepped_sine_of_a_linear_isolator_matches_the_closed_form():
    lin = ODD.linear().replace(zeta=0.2)  # transient gone after 40 cycles: e^-(50) and less
    Z = 0.002
    om = [0.5 * lin.omega_n, 1.0 * lin.omega_n, 2.0 * lin.omega_n]
    sw = qf.stepped_sine(lin, Z, om, settle_cycles=40, record_cycles=3, rtol=1e-10, atol=1e-14)
    for i, w in enumerate(om):
        Ta, Tr = _linear_H(lin, w)
        # rtol 1e-10 integration, first harmonic by quadrature: measured error <= 7e-11;
        # 1e-8 is a 100x margin and a million times below a 1 % mutant.
        assert sw.T_abs[i] == pytest.approx(Ta, rel=1e-8)
        assert sw.T_rel[i] == pytest.approx(Tr, rel=1e-8)
        assert sw.X1[i] == pytest.approx(Ta * Z, rel=1e-8)
        assert sw.U1[i] == pytest.approx(Tr * Z, rel=1e-8)
        # one harmonic: half peak-to-peak and max |x| = first-harmonic amplitude, up to the
        # parabolic peak refinement on 64 samples per cycle (measured <= 2.0e-6): 2e-5
        assert sw.T_abs_pp[i] == pytest.approx(Ta, rel=2e-5)
        assert sw.X_half_pp[i] == pytest.approx(Ta * Z, rel=2e-5)
        assert sw.X_max[i] == pytest.approx(Ta * Z, rel=2e-5)
        # steady linear response has no offset (measured 4e-13 Z)
        assert abs(sw.x_mean[i]) < 1e-10 * Z
    assert sw.Z == Z and not sw.slipped.any()
    assert list(sw.cycles) == [43, 43, 43]


def test_steady_hysteresis_loop_is_exactly_the_last_period():
    lin = ODD.linear().replace(zeta=0.2)
    Z, w, n = 0.002, 0.8 * lin.omega_n, 64
    u, F = qf.steady_hysteresis_loop(lin, Z, w, cycles=40, n=n)
    assert u.size == F.size == n + 1  # both ends of the period
    _, Tr = _linear_H(lin, w)
    # samples of U sin(w t + phi) at 64 per period: max within 1 - cos(pi/64) = 1.2e-3 below
    # U (measured 7.8e-4)
    assert Tr * Z * (1 - 1.3e-3) <= np.abs(u).max() <= Tr * Z * (1 + 1e-8)
    assert u[-1] == pytest.approx(u[0], abs=1e-9 * Tr * Z)  # one whole period (2.5e-12)
    # no friction: the element force is the spring force kv u of the linear spring
    np.testing.assert_allclose(F, lin.kv * u, rtol=1e-12, atol=1e-12 * lin.kv * np.abs(u).max())


# -- random ---------------------------------------------------------------------------------
def test_noise_record_times_and_default_psd_segment():
    e = qf.white_noise(qf.g2_per_hz(0.05), (5.0, 300.0), 1.25, 1000.0, seed=3)
    assert e.acc.size == 1250
    assert e.duration == pytest.approx(1.25, rel=1e-15)  # samples / fs
    np.testing.assert_allclose(e.t, np.arange(1250) / 1000.0, rtol=1e-15)
    assert qf.g2_per_hz(1.0) == pytest.approx(9.80665**2, rel=1e-15)
    assert e.S0 == pytest.approx(0.05 * 9.80665**2, rel=1e-15)
    # default segment: the power of two nearest fs (1000 -> 1024), at most len(x) -> 1024;
    # default overlap half a segment, as scipy's default
    f, S = qf.psd(e.acc, e.fs)
    fr, Sr = signal.welch(e.acc, e.fs, "hann", nperseg=1024)
    np.testing.assert_allclose(f, fr, rtol=1e-15)
    np.testing.assert_allclose(S, Sr, rtol=0, atol=1e-12 * Sr.max())
    # fs = 700: nearest power of two 512; a record shorter than that: its own length
    f, S = qf.psd(e.acc[:600], 700.0)
    assert f[1] == pytest.approx(700.0 / 512, rel=1e-15)
    f, S = qf.psd(e.acc[:300], 700.0)
    assert f[1] == pytest.approx(700.0 / 300, rel=1e-15)


# -- multi-harmonic balance results --------------------------------------------------------
@pytest.fixture(scope="module")
def mhb_pair():
    Z = 0.055 * ODD.a
    w = (0.3 * ODD.omega_n, 0.6 * ODD.omega_n)
    return (
        qf.frf(ODD, Z, omega=w, harmonics=5),
        qf.frf(ODD, Z, omega=w, harmonics=5, full_harmonics=True),
    )


def _fourier(x, orders):
    """(mean, [(a_k, b_k)]) of x(theta_j) = c0 + sum a_k sin k theta + b_k cos k theta by FFT."""
    n = x.size
    X = np.fft.rfft(x) / n
    return X[0].real, [(-2 * X[k].imag, 2 * X[k].real) for k in orders]


@pytest.mark.parametrize("full", [False, True])
def test_mhb_time_signal_and_amplitudes_against_an_fft(mhb_pair, full):
    import dataclasses

    r = mhb_pair[int(full)]
    assert r.orders == ([1, 2, 3, 4, 5] if full else [1, 3, 5])
    # Arbitrary coefficients (a symmetric response has no mean and no even orders, which would
    # hide a dropped mean or a shifted column): synthesis checked by numpy's FFT.
    rng = np.random.default_rng(1)
    q = rng.normal(size=(2, r.coefficients.shape[1])) * 1e-3
    rq = dataclasses.replace(r, coefficients=q)
    n = 64  # > 2 * 5: no aliasing
    th, x, u = rq.time_signal(1, n=n)
    np.testing.assert_allclose(th, 2 * np.pi * np.arange(n) / n, rtol=1e-15)
    mean, ab = _fourier(x, rq.orders)
    off = 1 if full else 0
    # FFT of 64 samples: rounding ~1e-16 of max |x| ~ 5e-3; 1e-15 absolute is plenty
    assert mean == pytest.approx(q[1, 0] if full else 0.0, abs=1e-15)
    for i, (a, b) in enumerate(ab):
        assert a == pytest.approx(q[1, off + 2 * i], abs=1e-15)
        assert b == pytest.approx(q[1, off + 2 * i + 1], abs=1e-15)
    # u = x - z, z = Z sin(theta): only the first sine coefficient changes, by -Z
    mean_u, ab_u = _fourier(u, rq.orders)
    assert ab_u[0][0] == pytest.approx(q[1, off] - r.Z, abs=1e-15)
    np.testing.assert_allclose(ab_u[0][1], ab[0][1], rtol=0, atol=1e-15)
    np.testing.assert_allclose(ab_u[1:], ab[1:], rtol=0, atol=1e-15)
    assert mean_u == pytest.approx(mean, abs=1e-15)
    amp = rq.harmonic_amplitudes()
    assert amp.shape == (2, len(rq.orders))
    np.testing.assert_allclose(amp[1], [math.hypot(a, b) for a, b in ab], rtol=1e-12)


@pytest.mark.parametrize("full", [False, True])
def test_mhb_peak_to_peak_fields_against_the_time_signal(mhb_pair, full):
    r = mhb_pair[int(full)]
    for k in (0, int(np.argmax(r.T_abs)), len(r.omega) - 1):
        _, x, u = r.time_signal(k, n=20000)
        # the half peak-to-peak of 20000 samples is below the true one by at most
        # ~ (pi/20000)^2 / 2 * 25 (fifth harmonic) = 3e-7 relative: 1e-6
        assert r.x_pp[k] == pytest.approx(np.ptp(x) / 2, rel=1e-6)
        assert r.u_pp[k] == pytest.approx(np.ptp(u) / 2, rel=1e-6)
        assert r.T_abs_pp[k] == pytest.approx(np.ptp(x) / 2 / r.Z, rel=1e-6)
        assert r.T_rel_pp[k] == pytest.approx(np.ptp(u) / 2 / r.Z, rel=1e-6)
        # the first harmonic of the time signal is what T_abs / T_rel report
        _, ab = _fourier(x[::625], [1])  # 32 samples, exact for orders <= 15
        assert r.T_abs[k] == pytest.approx(math.hypot(*ab[0]) / r.Z, rel=1e-12)
    assert all(a.size == 512 for a in r.time_signal(0))  # default n
    df = r.to_dataframe()
    for col in ("aft_error", "hill_accuracy", "hill_accuracy_dominant", "T_abs_pp"):
        np.testing.assert_array_equal(df[col], getattr(r, col))


# -- element helpers -------------------------------------------------------------------------
def test_slip_offset_and_transition_angle_shapes_values_and_no_warnings():
    import warnings

    from _reference import slip_deflection

    d = float(slip_deflection(ODD.kv, ODD.kh, ODD.a, ODD.L0, ODD.slip_force))
    U = np.array([[0.5 * d, 2.0 * d], [3.0 * d, 10.0 * d]])
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the stuck entries must not warn (NaN by design)
        w0 = qf.slip_offset(ODD, U)
        psi = qf.transition_angle(ODD, U)
        psi_stuck = qf.transition_angle(ODD, 0.0)
    assert w0.shape == psi.shape == (2, 2)
    # w0 = U - d (0 when stuck); d from the 40-digit reference: 1e-13 relative of U
    np.testing.assert_allclose(w0, np.where(U > d, U - d, 0.0), rtol=0, atol=1e-13 * U.max())
    # Negative slip starts where the stretch U sin(psi) - (U - d) reaches -d:
    # sin(psi1) = 1 - 2 d / U, psi1 in (pi/2, 3 pi/2): psi1 = pi - asin(1 - 2 d/U)
    # (conditioning of asin: 1e-12 absolute is ample for these U; a 1 % mutant moves it 1e-2).
    want = np.where(U > d, np.pi - np.arcsin(1 - 2 * d / np.where(U > d, U, 1.0)), np.nan)
    np.testing.assert_allclose(psi, want, rtol=0, atol=1e-12)
    assert math.isnan(psi_stuck)
    # a scalar in, a float out
    s = qf.slip_offset(ODD, 4.0 * d)
    p = qf.transition_angle(ODD, 4.0 * d)
    assert type(s) is float and type(p) is float
    assert s == pytest.approx(3.0 * d, rel=1e-13)
    assert p == pytest.approx(math.pi - math.asin(0.5), abs=1e-12)
    assert qf.slip_offset(ODD, 0.25 * d) == 0.0


# -- stability helpers --------------------------------------------------------------------------
def _hill_det_roots(iso, omega, J):
    """The four roots of det(lambda^2 m I + lambda (c I + 2 m omega S) + J) by mpmath."""
    m, c, w = mp.mpf(iso.m), mp.mpf(iso.c), mp.mpf(omega)
    j = [[mp.mpf(J[0][0]), mp.mpf(J[0][1])], [mp.mpf(J[1][0]), mp.mpf(J[1][1])]]
    coef = [
        m * m,
        2 * c * m,
        4 * m * m * w * w + m * (j[0][0] + j[1][1]) + c * c,
        2 * w * m * (j[1][0] - j[0][1]) + c * (j[0][0] + j[1][1]),
        j[0][0] * j[1][1] - j[0][1] * j[1][0],
    ]
    return sorted((complex(r) for r in mp.polyroots(coef, maxsteps=200, extraprec=60)),
                  key=lambda z: (-z.real, z.imag))  # fmt: skip


def _root_distance(got, ref):
    """Largest distance from a reference root to the nearest computed one (and back)."""
    got = list(got)
    return max(
        max(min(abs(g - r) for g in got) for r in ref),
        max(min(abs(g - r) for r in ref) for g in got),
    )


@pytest.mark.parametrize("shape", [(2, 2), (2, 3)])
def test_floquet_exponents_of_a_2x2_and_a_2x3_jacobian(shape):
    omega = 37.0
    J = [[-1.3e4, 2.1e3, 5.0], [-4.7e3, 9.0e3, -7.0]]
    jac = [row[: shape[1]] for row in J]
    ex, roots = qf.floquet_exponents(ODD, omega, jac)
    ref = _hill_det_roots(ODD, omega, J)
    # simple roots of a well-scaled quartic: measured agreement <= 2e-15 of max |root|;
    # 1e-12 leaves a 500x margin
    scale = max(abs(z) for z in ref)
    assert _root_distance(roots, ref) < 1e-12 * scale
    assert ex.shape == (2,)
    assert abs(ex[0].real - ref[0].real) < 1e-10 * scale  # the largest real part first


@pytest.mark.parametrize("omega", [0.0, -1.0, math.inf, math.nan])
def test_floquet_exponents_and_mhb_hill_refuse_a_bad_omega(omega):
    from qzsfric.mhb import hill

    with pytest.raises(ValueError, match=r"omega = .* is invalid: allowed range is 0 < omega"):
        qf.floquet_exponents(ODD, omega, [[1.0, 0.0], [0.0, 1.0]])
    with pytest.raises(ValueError, match=r"omega = .* is invalid: allowed range is 0 < omega"):
        hill(ODD, omega, np.eye(2), 1)


def test_floquet_exponents_small_omega_and_bad_jacobians():
    # 0 < omega < 1 rad/s is valid (a threshold at 1 would refuse it)
    ex, roots = qf.floquet_exponents(ODD, 0.5, [[1.0e4, 0.0], [0.0, 1.0e4]])
    ref = _hill_det_roots(ODD, 0.5, [[1.0e4, 0.0], [0.0, 1.0e4]])
    assert _root_distance(roots, ref) < 1e-12 * abs(ref[0])
    assert abs(ex[0].real - ref[0].real) < 1e-10 * abs(ref[0])
    # the multi-harmonic Hill method with H = 1 and the mean (3 unknowns), J = k I given as
    # integers: the mean mode m l^2 + c l + k = 0 and the first-harmonic pair decouple
    from qzsfric.mhb import hill

    k = 10000
    exh, _, _ = hill(ODD, 0.5, [[k, 0, 0], [0, k, 0], [0, 0, k]], 1)
    pair = _hill_det_roots(ODD, 0.5, [[k, 0], [0, k]])
    mean = -ODD.c / (2 * ODD.m)  # c^2 < 4 m k: complex pair with this real part
    want = max(max(z.real for z in pair), mean)
    assert exh[0].real == pytest.approx(want, rel=1e-9)
    for bad in ([[1.0, math.nan], [0.0, 1.0]], [[1.0, 0.0, 0.0]] * 3, [[1.0, 2.0]]):
        with pytest.raises(ValueError, match=r"jacobian must be a finite 2x2 or 2x3 array"):
            qf.floquet_exponents(ODD, 10.0, bad)


# -- Monte Carlo checkpoints ------------------------------------------------------------------
def test_monte_carlo_store_resumes_from_the_chunks_on_disk(tmp_path):
    """In process (the SIGKILL test runs a subprocess, out of reach of the mutation run): the
    resumed campaign reads the finished chunks back (a chunk edited on disk shows up in the
    result) and recomputes the missing ones bit for bit."""
    kw = dict(duration=0.6, fs=2000.0, band=(1.0, 400.0), seed=2, progress=False, threads=1)
    S0 = qf.g2_per_hz(0.1)
    store = tmp_path / "campaigns" / "store"  # parents are created too
    fresh = qf.monte_carlo(ODD, 4, S0, **kw)
    first = qf.monte_carlo(ODD, 4, S0, store=store, chunk_size=1, **kw)
    np.testing.assert_array_equal(first.psd_runs, fresh.psd_runs)
    chunks = sorted(p.name for p in store.glob("chunk_*.npz"))
    assert chunks == [f"chunk_{i:09d}_{i + 1:09d}.npz" for i in range(4)]
    assert not list(store.glob(".tmp-*"))  # atomic writes leave nothing behind
    manifest = json.loads((store / "manifest.json").read_text())
    assert manifest["format"] == 2 and manifest["config"]["seed"] == 2
    assert manifest["config"]["duration"] == 0.6 and len(manifest["key"]) == 16
    # lose run 2, edit run 0 on disk
    (store / chunks[2]).unlink()
    with np.load(store / chunks[0]) as z:
        edited = {k: z[k] for k in z.files}
    edited["rms_acc"] = edited["rms_acc"] * 2.0
    np.savez(store / chunks[0], **edited)
    # ... and record its checksum, as a legitimate writer would (an edit the manifest does not
    # know of is a damaged chunk: tests/test_first_hour.py)
    manifest["chunks"][chunks[0]] = hashlib.sha256((store / chunks[0]).read_bytes()).hexdigest()
    (store / "manifest.json").write_text(json.dumps(manifest))
    resumed = qf.monte_carlo(ODD, 4, S0, store=store, chunk_size=1, **kw)
    assert resumed.rms[0] == 2.0 * fresh.rms[0]  # read back, not recomputed
    np.testing.assert_array_equal(resumed.rms[1:], fresh.rms[1:])
    np.testing.assert_array_equal(resumed.psd_runs, fresh.psd_runs)
    np.testing.assert_array_equal(resumed.event_rate, fresh.event_rate)
    assert list(resumed.runs) == [0, 1, 2, 3] and (store / chunks[2]).exists()
    with pytest.raises(ValueError) as ei:
        qf.monte_carlo(ODD, 4, S0, store=store, **{**kw, "seed": 3})
    msg = str(ei.value)  # names the directory and both keys
    assert msg.startswith(f"store = {str(store)!r} holds a campaign with different settings")
    assert f"(key {manifest['key']} != " in msg and msg.endswith("; use another directory")
    # chunks of several runs are read back run by run, in order
    store2 = tmp_path / "store2"
    qf.monte_carlo(ODD, 4, S0, store=store2, chunk_size=2, **kw)
    again = qf.monte_carlo(ODD, 4, S0, store=store2, chunk_size=2, **kw)  # all from disk
    assert list(again.runs) == [0, 1, 2, 3]
    np.testing.assert_array_equal(again.rms, fresh.rms)
    np.testing.assert_array_equal(again.psd_runs, fresh.psd_runs)


def test_sweep_dataframe_columns_are_the_sweep_fields():
    sw = qf.stepped_sine(ODD, 0.055 * ODD.a, [20.0, 60.0], settle_cycles=2, record_cycles=1)
    df = sw.to_dataframe()
    cols = ["omega", "X_max", "T_abs", "T_rel", "T_abs_pp", "x_mean", "slipped", "cycles"]
    assert list(df.columns) == [*cols, "events"]
    for c in [*cols, "events"]:
        np.testing.assert_array_equal(df[c].to_numpy(), getattr(sw, c))


def test_steady_hysteresis_loop_after_one_cycle_from_rest_matches_solve_ivp():
    """cycles = 1: the 'last period' is the first one, transient included, so the number of
    cycles integrated and the sampling of the period both show (e^(-zeta omega_n T) = 0.2)."""
    from scipy.integrate import solve_ivp

    lin = ODD.linear().replace(zeta=0.2)
    Z, w, n = 0.002, 0.8 * lin.omega_n, 100
    T = 2 * math.pi / w
    u, F = qf.steady_hysteresis_loop(lin, Z, w)  # defaults: 200 cycles, n = 256
    assert u.size == F.size == 257
    for cycles in (1, 2):
        u, F = qf.steady_hysteresis_loop(lin, Z, w, cycles=cycles, n=n)
        assert u.size == n + 1

        def rhs(t, y):
            # m u'' + c u' + kv u = -m z'', z = Z sin(w t)
            return [y[1], (-lin.c * y[1] - lin.kv * y[0] + lin.m * Z * w * w * math.sin(w * t))
                    / lin.m]  # fmt: skip

        t = (cycles - 1) * T + np.arange(n + 1) * T / n
        ref = solve_ivp(rhs, (0, cycles * T), [0.0, 0.0], t_eval=t, rtol=1e-12, atol=1e-16,
                        method="DOP853")  # fmt: skip
        # rtol 1e-10 / atol 1e-14 against a 1e-12 reference: measured <= 1e-9 of max |u|
        np.testing.assert_allclose(u, ref.y[0], rtol=0, atol=1e-8 * np.abs(ref.y[0]).max())
        np.testing.assert_allclose(F, lin.kv * u, rtol=1e-12, atol=1e-20)


def test_friction_force_history_sizes_follow_points_per_cycle_and_forwarded_options():
    t, F, om = qf.friction_force_history(ODD, 0.05 * ODD.a, [20.0, 30.0])  # 32 per cycle
    assert t.size == F.size == om.size == 2 * 15 * 32
    t, F, om = qf.friction_force_history(
        ODD, 0.05 * ODD.a, [20.0, 30.0], points_per_cycle=1, settle_cycles=1, record_cycles=2
    )
    assert t.size == 2 * 3 * 1
    np.testing.assert_array_equal(om, [20.0] * 3 + [30.0] * 3)
    # one sample per cycle, at the start of each cycle: t = k T1, then 3 T1 + k T2
    T1, T2 = 2 * math.pi / 20.0, 2 * math.pi / 30.0
    want = [0.0, T1, 2 * T1, 3 * T1, 3 * T1 + T2, 3 * T1 + 2 * T2]
    np.testing.assert_allclose(t, want, rtol=1e-12)


_Z = 0.05 * ODD.a
_INT_BOUNDS = [
    # (call with the value v, parameter name, lowest allowed, highest allowed)
    (lambda v: qf.steady_hysteresis_loop(ODD, _Z, 30.0, cycles=v, n=8), "cycles", 1, 10**7),
    (lambda v: qf.steady_hysteresis_loop(ODD, _Z, 30.0, cycles=1, n=v), "n", 4, 10**6),
    (
        lambda v: qf.friction_force_history(ODD, _Z, [30.0], v, settle_cycles=0, record_cycles=1),
        "points_per_cycle",
        1,
        10**6,
    ),  # fmt: skip
    (lambda v: qf.stepped_sine(ODD, _Z, [30.0], v, 1), "settle_cycles", 0, 10**7),
    (lambda v: qf.stepped_sine(ODD, _Z, [30.0], 0, v), "record_cycles", 1, 10**7),
    (lambda v: qf.stepped_sine(ODD, _Z, [30.0], 0, 1, max_cycles=v), "max_cycles", 1, 10**9),
    (
        lambda v: qf.stepped_sine(ODD, _Z, [30.0], 0, 1, samples_per_cycle=v),
        "samples_per_cycle",
        8,
        10**6,
    ),  # fmt: skip
    (
        lambda v: qf.stepped_sine(ODD, _Z, [30.0], 0, 1, history_per_cycle=v),
        "history_per_cycle",
        0,
        10**6,
    ),  # fmt: skip
    (lambda v: qf.stepped_sine(ODD, _Z, [30.0], 0, 1, max_steps=v), "max_steps", 1, 2**62),
    (
        lambda v: qf.simulate(ODD, qf.harmonic_base(_Z, 30.0), 1e-3, max_steps=v),
        "max_steps",
        1,
        2**62,
    ),  # fmt: skip
    (
        lambda v: qf.simulate_many(ODD, [qf.harmonic_base(_Z, 30.0)], 1e-3, threads=v),
        "threads",
        1,
        4096,
    ),  # fmt: skip
]


@pytest.mark.parametrize("call,name,lo,hi", _INT_BOUNDS, ids=[b[1] for b in _INT_BOUNDS])
def test_integer_options_accept_the_lowest_value_and_name_the_range_outside(call, name, lo, hi):
    for v in (lo - 1, hi + 1):
        msg = f"{name} = {v} is invalid: allowed range is integers {lo} <= {name} <= {hi}"
        with pytest.raises(ValueError, match="^" + msg.replace("^", r"\^") + "$"):
            call(v)
    try:
        call(lo)  # the lowest documented value is accepted (and runs)
    except qf.SolverError as e:  # max_steps = 1 is accepted, and then not enough
        assert name == "max_steps" and "max_steps" in str(e)


_MESSAGES = [
    # (call, exception, the whole message): the project's rule for bad input is one line naming
    # the parameter as passed, its value and the allowed range (units included)
    (lambda: qf.paper_omegas(-1.0), ValueError,
     "w_min = -1.0 is invalid: allowed range is 0 < w_min < inf (finite) [rad/s]"),
    (lambda: qf.paper_omegas(3.0, math.inf), ValueError,
     "w_max = inf is invalid: allowed range is 0 < w_max < inf (finite) [rad/s]"),
    (lambda: qf.paper_omegas(3.0, 50.0, 0.0), ValueError,
     "step = 0.0 is invalid: allowed range is 0 < step < inf (finite) [rad/s]"),
    (lambda: qf.paper_omegas(5.0, 5.0), ValueError,
     "w_max = 5.0 is invalid: allowed range is w_max > w_min = 5.0"),
    (lambda: qf.sampled_base([1.0, 2.0], -3.0), ValueError,
     "fs = -3.0 is invalid: allowed range is 0 < fs < inf (finite) [Hz]"),
    (lambda: qf.sampled_base(object(), 10.0), TypeError,
     "acc must be an array of floats, got object"),
    (lambda: qf.sampled_base([[1.0, 2.0]], 10.0), ValueError,
     "acc must be one-dimensional, got shape (1, 2)"),
    (lambda: qf.sampled_base([1.0], 10.0), ValueError,
     "len(acc) = 1 is invalid: allowed range is at least 2 samples"),
    (lambda: ODD.stiffness("abc"), TypeError, "s must be a float or an array of floats, got 'abc'"),
    (lambda: ODD.spring_force("abc"), TypeError,
     "s must be a float or an array of floats, got 'abc'"),
    (lambda: qf.floquet_exponents(ODD, 10.0, np.ones((3, 3))), ValueError,
     "jacobian must be a finite 2x2 or 2x3 array, got shape (3, 3)"),
    (lambda: qf.slip_offset(ODD, "abc"), TypeError,
     "U must be a float or an array of floats, got 'abc'"),
    (lambda: qf.slip_offset("x", 1.0), TypeError, "iso must be a qzsfric.Isolator, got str"),
    (lambda: qf.simulate_many(ODD, [qf.harmonic_base(0.001, 10.0)], 0.01, lanes=3), ValueError,
     "lanes = 3 is invalid: allowed values are 1, 2, 4 or 8"),
    (lambda: qf.simulate_many(ODD, 5, 1.0), TypeError,
     "excs must be a sequence of excitations, got int"),
    (lambda: qf.simulate_many(ODD, [qf.harmonic_base(0.001, 10.0)], -1.0), ValueError,
     "t_end = -1.0 is invalid: allowed range is 0 < t_end < inf (finite) [s]"),
]  # fmt: skip


@pytest.mark.parametrize("call,exc,message", _MESSAGES, ids=[m[2][:30] for m in _MESSAGES])
def test_bad_input_messages_in_full(call, exc, message):
    with pytest.raises(exc) as ei:
        call()
    assert str(ei.value) == message


def test_sampled_base_copies_converts_and_freezes_its_samples():
    user = np.array([0.0, 1.5, -2.0, 0.25])
    sb = qf.sampled_base(user, 100.0)
    assert user.flags.writeable  # the caller's array is neither frozen ...
    user[1] = 99.0
    assert sb.acc[1] == 1.5  # ... nor shared
    assert not sb.acc.flags.writeable
    with pytest.raises(ValueError):
        sb.acc[0] = 1.0
    ints = qf.sampled_base([0, 3, -1], 10.0)  # integers become float samples
    assert ints.acc.dtype == np.float64
    tr = qf.simulate(ODD.linear(), ints, t_end=0.2, fs_out=10.0)
    assert tr.t.size == 3 and np.isfinite(tr.acc).all()


def test_rms_of_large_integers_does_not_overflow():
    # int64 squares overflow beyond 3e9; the RMS of (3e10, 4e10) is 1e10 sqrt(12.5) exactly
    # up to rounding
    assert qf.rms([3 * 10**10, 4 * 10**10]) == pytest.approx(1e10 * math.sqrt(12.5), rel=1e-15)


def test_simulate_many_defaults_and_output_rate_match_simulate_and_the_closed_form():
    lin = ODD.linear().replace(zeta=0.2)
    Z, w = 0.002, 0.7 * lin.omega_n
    exc = qf.harmonic_base(Z, w)
    t_end = 40 * exc.period  # transient e^-(0.2 * 40 * 2 pi / 0.7) ~ 1e-31: steady
    many = qf.simulate_many(lin, [exc, exc], t_end, summary=True)
    one = qf.simulate(lin, exc, t_end, summary=True)
    tr = qf.simulate(lin, exc, t_end)  # default fs_out: 64 samples per period
    Ta, Tr = _linear_H(lin, w)
    for s in many:
        # the same defaults as simulate (t_stat = 0, harmonic_cycles = 10): bit for bit
        assert s == one
        # first harmonic over the last cycles against the closed form (measured 1e-10)
        assert s.x1 == pytest.approx(Ta * Z, rel=1e-8)
        assert s.u1 == pytest.approx(Tr * Z, rel=1e-8)
        # statistics from t_stat = 0: the whole run, as over the stored samples
        assert s.n == tr.t.size
        assert s.rms_u == pytest.approx(math.sqrt(float(np.mean(tr.u**2))), rel=1e-12)
    trs = qf.simulate_many(lin, [exc], t_end, fs_out=100.0)
    assert trs[0].t.size == int(t_end * 100.0) + 1
    np.testing.assert_allclose(np.diff(trs[0].t), 0.01, rtol=1e-9)
    # the initial state is forwarded: u(0) = 1 mm, then the free decay plus the forced response
    (tri,) = qf.simulate_many(lin, [exc], 0.05, initial=(1e-3, 0.0, 0.0))
    assert tri.u[0] == 1e-3
    ref = qf.simulate(lin, exc, 0.05, initial=(1e-3, 0.0, 0.0))
    np.testing.assert_array_equal(tri.u, ref.u)


def test_hysteresis_loop_default_points_single_amplitude_and_stuck_values():
    from _reference import slip_deflection

    d = float(slip_deflection(ODD.kv, ODD.kh, ODD.a, ODD.L0, ODD.slip_force))
    U = 0.5 * d  # fully stuck: F = g(u) on the whole loop
    u, F = qf.hysteresis_loop(ODD, U)
    assert u.size == F.size == 721  # psi = k pi / 360
    psi = [mp.mpf(k) * mp.pi / 360 for k in range(721)]
    kv, kh, a, L0 = (mp.mpf(repr(v)) for v in (ODD.kv, ODD.kh, ODD.a, ODD.L0))
    uu = [mp.mpf(repr(U)) * mp.sin(p) for p in psi]
    g = [(kv + kh * (1 - L0 / mp.sqrt(s * s + a * a))) * s for s in uu]
    np.testing.assert_allclose(u, [float(x) for x in uu], rtol=0, atol=1e-15 * U)  # ~ulp
    # g near the origin of this non-QZS spring is well conditioned: 1e-13 of the slip force
    np.testing.assert_allclose(F, [float(x) for x in g], rtol=0, atol=1e-13 * ODD.slip_force)
    # a one-element array is a single amplitude too
    u1, F1 = qf.hysteresis_loop(ODD, [U])
    np.testing.assert_array_equal(F1, F)
    with pytest.raises(ValueError) as ei:
        qf.hysteresis_loop(ODD, [U, 2 * U])
    assert str(ei.value) == "U must be a single amplitude, got an array of shape (2,)"
    for n in (2.5, 1, True, 10_000_001):
        with pytest.raises(ValueError, match="allowed range is integers 2 <= n <= 1e7"):
            qf.hysteresis_loop(ODD, U, n)
    u2, F2 = qf.hysteresis_loop(ODD, U, 2)  # the lowest allowed: psi = 0 and 2 pi
    assert u2.size == 2 and abs(u2[1]) < 1e-15 * U and abs(F2[0]) < 1e-12
