"""Multi-harmonic balance (AFT): checks against independent computations.

References: the closed-form single-harmonic balance (elliptic integrals, verified to 1e-13 against
mpmath in the element tests); central finite differences; brute-force steady-state time
integration (``tests/_timeint.py``: fixed-step RK4 with a return-mapping friction element, no
harmonic balance inside); the linear oscillator's exact Floquet exponents.
"""

from __future__ import annotations

import math

import _eventint
import numpy as np
import pytest
import qzsfric as qf
from _timeint import spring, steady_state
from qzsfric.continuation import residual as hb1_residual
from qzsfric.mhb import element_march, hill, mhb_residual
from scipy.optimize import brentq

# The tests that compare branch points near target frequencies need the dense point set of the
# angle step control (the default accuracy control may put no point within 0.005 of a target).
DENSE = qf.ContinuationOptions(step_control="angle")

ISO = qf.Isolator.paper()
WN = ISO.omega_n
WINDOW = (0.02 * WN, 0.6 * WN)
LIN_JENKINS = qf.Isolator(m=1.0, kv=2e4, kh=0.0, a=0.08, L0=0.16, slip_force=10.0, zeta=0.015)


# -- H = 1 through AFT against the closed form -------------------------------------------------


def test_h1_aft_residual_converges_to_closed_form_as_samples_grow():
    Z = 0.055 * ISO.a
    d = ISO.slip_deflection
    w = 0.16 * WN
    for xs, xc in [(Z + 0.3 * d, 0.2 * d), (Z + 1.5 * d, -0.9 * d), (Z - 4.0 * d, 3.0 * d)]:
        r_exact, j_exact, U = hb1_residual(ISO, Z, xs, xc, w)
        errs = []
        for n in (64, 128, 256, 512, 1024, 2048):
            r, j, stuck = mhb_residual(ISO, Z, [xs, xc], w, 1, samples=n)
            assert stuck == (U <= d)
            errs.append(np.abs(r - r_exact).max() / ISO.slip_force)
        errs = np.array(errs)
        if U <= d:
            # stuck: F = g(u) is smooth and periodic, the DFT is spectrally exact
            assert errs.max() < 1e-12, errs
        else:
            # stick-slip: samples are exact and the slope jumps at the stick->slip transitions
            # are corrected (Euler-Maclaurin), leaving O(N^-3) from the curvature jumps, with an
            # oscillating constant (transition position between samples). Over 64 -> 2048 (32x):
            # N^-2 would give 1024x, N^-3 32768x; demand > 3000x and a fitted slope < -2.5.
            slope = np.polyfit(np.log([64, 128, 256, 512, 1024, 2048]), np.log(errs), 1)[0]
            assert errs[-1] < errs[0] / 3000 and slope < -2.5, (errs, slope)
            # at the default N (128 for H = 1): measured 5.7e-6 and 7.1e-6 of the slip force
            assert errs[1] < 1e-5, errs
            # at N = 1024 (the README's validation row): measured 2.3e-9 and 1.15e-8
            assert errs[4] < 2e-8, errs


def test_h1_aft_branch_matches_closed_form_branch():
    Z = 0.055 * ISO.a
    ref = qf.frf(ISO, Z, omega=WINDOW)
    errs = []
    for n in (128, 1024):
        r = qf.frf(ISO, Z, omega=WINDOW, aft=True, samples=n)
        assert isinstance(r, qf.MHBFRF) and r.status == "complete"
        assert len(r.folds) == len(ref.folds) == 2
        e = max(abs(a - b) / WN for a, b in zip(r.folds, ref.folds, strict=True))
        pk = abs(r.peak("rel").omega - ref.peak("rel").omega) / WN
        errs.append(max(e, pk))
        # one harmonic: half peak-to-peak equals the first-harmonic amplitude exactly
        np.testing.assert_allclose(r.T_abs_pp, r.T_abs, rtol=1e-9)
        np.testing.assert_allclose(r.T_rel_pp, r.T_rel, rtol=1e-9)
        # the stick-slip stretches agree (slip onset/end located on both)
        for (a0, a1), (b0, b1) in zip(r.slip_ranges, ref.slip_ranges, strict=True):
            assert abs(a0 - b0) / WN < 5e-4 and abs(a1 - b1) / WN < 5e-4
    # AFT force error ~1e-5 slip force at N = 128 shifts folds and peaks by up to ~2e-5 in
    # Omega (measured; the flat peak of T_rel moves most; refined points are located to 1e-8);
    # 8x the samples must bring it down by more than 8^2 = 64 (N^-3 expected: 512).
    print("H=1 AFT vs closed form, max |dOmega| of folds and peak:", errs)
    assert errs[0] < 5e-5 and errs[1] < errs[0] / 64, errs


# -- exact Jacobian ------------------------------------------------------------------------------


@pytest.mark.parametrize("full", [False, True])
@pytest.mark.parametrize("amp", [0.5, 2.0, 6.0])
def test_jacobian_matches_finite_differences(full, amp):
    Z = 0.045 * ISO.a
    d = ISO.slip_deflection
    H = 7
    orders, mean = qf.mhb.harmonic_orders(H, full)
    rng = np.random.default_rng(3)
    q = []
    if mean:
        q.append(0.02 * amp * d)
    for k in orders:
        q += list(amp * d * rng.normal(size=2) / k**2)
    q = np.array(q)
    q[1 if mean else 0] += Z
    w = 0.17 * WN
    r, J, _ = mhb_residual(ISO, Z, q, w, H, full_harmonics=full)
    n = len(q)
    for j in range(n + 1):
        h = 1e-7 * d if j < n else 1e-6 * w
        qp, qm = q.copy(), q.copy()
        wp = wm = w
        if j < n:
            qp[j] += h
            qm[j] -= h
        else:
            wp, wm = w + h, w - h
        fd = (
            mhb_residual(ISO, Z, qp, wp, H, full_harmonics=full)[0]
            - mhb_residual(ISO, Z, qm, wm, H, full_harmonics=full)[0]
        ) / (2 * h)
        # piecewise-smooth map: central differences exact to O(h^2) ~ 1e-14 unless a sample
        # switches stick/slip within +-h (not at these points); rounding eps |R| / h ~ 1e-8 kv.
        # Measured: <= 5e-10 kv (odd set), <= 1.5e-8 kv (full set).
        np.testing.assert_allclose(J[:, j], fd, rtol=0, atol=1e-6 * ISO.kv)


def test_march_force_is_the_exact_loop_for_one_harmonic():
    # u = U sin(theta + phi): the marched samples must be the element's steady loop
    Z = 0.055 * ISO.a
    d = ISO.slip_deflection
    xs, xc = Z + 1.2 * d, 1.6 * d
    U, phi = math.hypot(xs - Z, xc), math.atan2(xc, xs - Z)
    th, F, _ = element_march(ISO, Z, [xs, xc], 1, samples=128)
    loop = qf.hysteresis_loop(ISO, U, n=721)  # only to check the API agrees in range
    assert np.abs(F).max() <= ISO.slip_force * (1 + 1e-12) and np.abs(loop[1]).max() <= 10.0001
    ref = np.array([_loop_force(U, t + phi) for t in th])
    # both exact: rounding only
    np.testing.assert_allclose(F, ref, rtol=0, atol=1e-10)


def _loop_force(U, psi):
    d = ISO.slip_deflection
    w0 = U - d
    psi1 = 1.5 * math.pi - 2 * math.asin(math.sqrt(w0 / U))
    p = (psi - math.pi / 2) % (2 * math.pi) + math.pi / 2
    sign = 1.0
    if p >= 1.5 * math.pi:
        p -= math.pi
        sign = -1.0
    return sign * (float(spring(ISO, U * math.sin(p) - w0)) if p <= psi1 else -ISO.slip_force)


# -- against brute-force time integration ------------------------------------------------------


def _initial_state(iso, Z, r, i):
    """(u, u', w) at t = 0 of branch point i (selects the branch for the time integration)."""
    c = r.coefficients[i]
    off = 1 if r.full_harmonics else 0
    x0 = (c[0] if off else 0.0) + c[off + 1 :: 2].sum()
    xd0 = r.omega[i] * sum(k * c[off + 2 * j] for j, k in enumerate(r.orders))
    _, F, _ = element_march(iso, Z, c, r.harmonics, samples=r.samples)
    s = brentq(lambda s: float(spring(iso, s)) - F[0], -1.0, 1.0, xtol=1e-16)
    return x0, xd0 - r.omega[i] * Z, x0 - s


def _compare(iso, Z, r, targets, steps=500):
    idx = []
    for target in targets:
        cand = [i for i in range(len(r.omega)) if r.stable[i] and abs(r.Omega[i] - target) < 0.004]
        assert cand, target
        # upper branch where multivalued, then the point nearest the target
        top = max(r.T_abs[i] for i in cand)
        cand = [i for i in cand if r.T_abs[i] > 0.8 * top]
        idx.append(min(cand, key=lambda i: abs(r.Omega[i] - target)))
    st = [_initial_state(iso, Z, r, i) for i in idx]
    xs, xc, hpp, periods, change = steady_state(
        iso, Z, r.omega[idx], *zip(*st, strict=True), steps=steps, tol=1e-10, min_periods=10
    )
    assert (change < 1e-10).all(), change
    t_ti = np.hypot(xs, xc) / Z
    return np.array(idx), t_ti / r.T_abs[idx] - 1, hpp / Z / r.T_abs_pp[idx] - 1


@pytest.mark.parametrize(
    "Z,targets",
    [(0.5e-3, (0.5, 0.8, 0.95, 1.0, 1.1, 1.5, 2.0)), (2e-3, (0.5, 0.8, 1.0, 1.2, 2.0))],
)
def test_linear_spring_jenkins_matches_time_integration(Z, targets):
    iso = LIN_JENKINS
    wn = iso.omega_n
    r = qf.frf(iso, Z, omega=(0.5 * wn, 2.0 * wn), harmonics=7, options=DENSE)
    assert r.status == "complete"
    targets = [min(max(t, 0.502), 1.998) for t in targets]
    idx, e1, epp = _compare(iso, Z, r, targets)
    print("linear Jenkins Z", Z, "Omega", r.Omega[idx].round(3), "stuck", r.stuck[idx])
    print("  T_abs rel err", e1, "T_abs_pp rel err", epp)
    # H = 7 truncation (measured against H = 15: < 1e-4 here), the RK4/return-mapping reference
    # at 500 steps per period (changes < 2e-5 when doubled), AFT sampling (~1e-5): 1e-3 is a
    # bound with a 5x margin that still catches a wrong loop, phase or sign (those give >1 %).
    assert np.abs(e1).max() < 1e-3
    # peak-to-peak: the reference takes the max over 500 samples per period (O(dt^2) ~ 2e-5)
    assert np.abs(epp).max() < 1e-3
    if Z == 0.5e-3:
        assert r.stuck.any() and (~r.stuck).any()  # both regimes on this curve


@pytest.mark.parametrize(
    "zhat,targets",
    [(0.035, (0.08, 0.12, 0.158, 0.3)), (0.055, (0.08, 0.13, 0.157, 0.175, 0.3))],
)
def test_table1_h7_first_harmonic_matches_time_integration(zhat, targets):
    Z = zhat * ISO.a
    r = qf.frf(ISO, Z, omega=WINDOW, harmonics=7, options=DENSE)
    assert r.status == "complete"
    idx, e1, epp = _compare(ISO, Z, r, targets)
    print("Table 1 Zhat", zhat, "Omega", r.Omega[idx].round(4), "stuck", r.stuck[idx])
    print("  T_abs rel err", e1, "T_abs_pp rel err", epp, "aft_error", r.aft_error[idx])
    # both stuck and stick-slip points are compared
    assert r.stuck[idx].any() and (~r.stuck[idx]).any()
    # H = 7 truncation on the stick-slip upper branch: measured 2.8e-5 (0.035), 2.9e-4 and
    # 4.7e-4 (0.055) (H = 15 gives 1-4e-5 against the same reference), asserted 7e-4; stuck
    # points measured <= 4.3e-8 (the RK4 reference's own error), asserted 2e-7.
    st = r.stuck[idx]
    assert np.abs(e1[~st]).max() < 7e-4, e1
    assert np.abs(e1[st]).max() < 2e-7, e1
    # half peak-to-peak: the reference's max over 500 samples per period (O(dt^2)); measured
    # <= 2.4e-4, asserted 5e-4
    assert np.abs(epp).max() < 5e-4, epp


def test_branch_leaves_a_slip_onset_it_could_not_leave_before():
    """A light contact (slip force 0.48 N; kv 46.4 kN/m, kh 16.3 kN/m, L0 0.164 m, zeta 0.0014)
    at Zhat 0.0055, H = 5: the slip onset at Omega 0.150475 was inserted, and then no step could
    leave it (the leaving piece turns back by more than 90 degrees in the scaled unknowns): the
    branch ended there with step_underflow after 8 points (so did H = 7; H = 3 and 9 passed). It
    now leaves the corner along the null direction of the Jacobian just beyond it: the branches
    complete with their slip onset at one Omega (bound 1e-9 relative; measured 1.1e-15, the
    onset lies in the stuck regime where the orders barely matter), and the H = 5 stick-slip
    points against the independent integrator agree within the H = 5 truncation (measured
    T_abs 5.1e-4 / 4.1e-4 and half peak-to-peak 2.2e-4 / 1.4e-3 at Omega 0.16 / 0.2; at H = 9
    points there measure 2.6e-5 / 2.2e-4 and 2.0e-4 / 1.3e-4; bounds 1e-3 and 3e-3). The
    corner crossed there is the located slip onset and is not reported a second time."""
    iso = qf.Isolator(
        m=1.0, kv=46434.5, kh=16291.8, a=0.08, L0=0.163924, slip_force=0.48149, zeta=0.00144318
    )
    wn, z = iso.omega_n, 0.00551928 * iso.a
    onset = {}
    for h in (3, 5, 7):
        r = qf.frf(iso, z, omega=(0.05 * wn, 3 * wn), harmonics=h)
        assert r.status == "complete", r.message
        (onset[h],) = [s.Omega for s in r.special if s.kind == "slip_onset"]
        # the corner left there is the located slip onset, not reported again
        assert not [s for s in r.special if s.kind == "corner"]
    assert abs(onset[5] / onset[3] - 1) < 1e-9 and abs(onset[5] / onset[7] - 1) < 1e-9, onset
    r = qf.frf(iso, z, omega=(0.05 * wn, 3 * wn), harmonics=5)
    idx, e1, epp = _compare(iso, z, r, (0.16, 0.2))
    print("light contact H = 5: Omega", r.Omega[idx], "T_abs", e1, "half pp", epp)
    assert not r.stuck[idx].any()
    assert np.abs(e1).max() < 1e-3 and np.abs(epp).max() < 3e-3


# -- Hill ----------------------------------------------------------------------------------------


def test_hill_linear_oscillator_exponents():
    iso = ISO.linear()
    w = 1.3 * WN
    H = 5
    orders, _ = qf.mhb.harmonic_orders(H, True)
    n = 2 * H + 1
    J = np.zeros((n, n))
    J[0, 0] = iso.kv
    for i, k in enumerate(orders):
        a, b = 1 + 2 * i, 2 + 2 * i
        J[a, a] = J[b, b] = iso.kv - iso.m * (k * w) ** 2
        J[a, b] = -iso.c * k * w
        J[b, a] = iso.c * k * w
    ex, acc, spec = hill(iso, w, J, H)
    # exact: s = -c/2m +- i omega_d, shifted by i k omega
    np.testing.assert_allclose(ex.real, -iso.c / (2 * iso.m), atol=1e-9 * w)
    assert acc < 1e-9 and len(spec) == 2 * n


def test_hill_stability_unstable_exactly_between_folds():
    Z = 0.055 * ISO.a
    r = qf.frf(ISO, Z, omega=WINDOW, harmonics=7)
    jd, ju = r.special_of("fold_jump_down")[0], r.special_of("fold_jump_up")[0]
    inner = np.arange(len(r.omega))
    between = (inner > jd.index) & (inner <= ju.index)
    assert not r.stable[between].any()
    assert r.stable[~between].all()
    # the stability changes are located at the folds
    loss = r.special_of("stability_loss")[0].Omega
    gain = r.special_of("stability_gain")[0].Omega
    assert abs(loss - jd.Omega) < 1e-6 and abs(gain - ju.Omega) < 1e-6
    # on the stable stuck branches the sibling indicator is small (converged spectrum)
    stuck_stable = r.stuck & r.stable & (r.Omega > 0.05)
    assert np.median(r.hill_accuracy[stuck_stable]) < 1e-3


# -- convergence helpers --------------------------------------------------------------------------


def test_aft_error_is_reported_and_small_at_the_default_rule():
    r = qf.frf(ISO, 0.055 * ISO.a, omega=WINDOW, harmonics=7)
    assert r.samples == qf.mhb.default_samples(7) == 128
    # residual with 2N at the N solution, over kv Z (Z = 4.4 mm, kv Z = 88 N): measured ~1e-7
    # on stick-slip points, rounding when stuck (smooth, spectrally exact)
    print("aft_error max", r.aft_error.max())
    assert r.aft_error.max() < 1e-5
    assert r.aft_error[r.stuck].max() < 1e-12
    r2 = qf.frf(ISO, 0.055 * ISO.a, omega=WINDOW, harmonics=7, samples=1024)
    assert r2.aft_error.max() < r.aft_error.max() / 8


def test_harmonic_convergence_shows_when_one_harmonic_suffices():
    hc = qf.harmonic_convergence(ISO, 0.055 * ISO.a, WINDOW, harmonics=[1, 3, 7, 11])
    df = hc.to_dataframe()
    print(df.to_string())
    assert list(df["harmonics"]) == [1, 3, 7, 11]
    jd = np.array([j[0] for j in hc.jump_down])
    # the jump-down fold moves by ~1 % from H = 1 to H = 3 and then settles (differences shrink)
    assert abs(jd[0] / jd[-1] - 1) > abs(jd[1] / jd[-1] - 1) > abs(jd[2] / jd[-1] - 1)
    assert hc.relative_change()[-1] == 0.0


def test_odd_harmonics_have_no_even_content_and_full_set_agrees():
    Z = 0.055 * ISO.a
    ro = qf.frf(ISO, Z, omega=WINDOW, harmonics=5)
    rf = qf.frf(ISO, Z, omega=WINDOW, harmonics=5, full_harmonics=True)
    # the full set converges to the symmetric solution: even coefficients vanish to the Newton
    # tolerance (measured <= 4e-7 Z, right after the slip onset where the mean is fixed only by
    # the gauge row mean(F) + kv mean(w) = 0; 1e-10 Z elsewhere)
    even = rf.coefficients[:, [0, 3, 4, 7, 8]]
    assert np.abs(even).max() < 2e-6 * Z
    assert np.median(np.abs(even)) < 1e-10 * Z
    for a, b in zip(ro.folds, rf.folds, strict=True):
        assert abs(a - b) / WN < 1e-8

    # the same stability changes: the odd branch has Hill's, the full set (the ratchet balance)
    # the exact multipliers of its slipping points, Hill where stuck. The gain, at the lower fold
    # in stick, agrees to 3e-15 WN; the loss, at the upper fold next to the slip end, lies 2.4e-7
    # in Omega before it on the full set (the balance's fold is the truncated system's, the
    # multiplier 1 the true dynamics' along the truncated motion: the H = 5 truncation; bound
    # 1e-6). On each branch exactly the points between the loss and the gain are unstable (the
    # two branches have different points: the odd one inserts its slip corners exactly).
    def changes(r):
        return [s for s in r.special if s.kind.startswith("stability")]

    assert [s.kind for s in changes(ro)] == [s.kind for s in changes(rf)]
    assert [s.kind for s in changes(ro)] == ["stability_loss", "stability_gain"]
    for a, b in zip(changes(ro), changes(rf), strict=True):
        assert abs(a.omega - b.omega) / WN < (1e-6 if a.kind == "stability_loss" else 1e-8)
    for r in (ro, rf):
        lo, hi = (s.index for s in changes(r))
        expect = np.ones(len(r.omega), dtype=bool)
        expect[lo + 1 : hi + 1] = False
        np.testing.assert_array_equal(r.stable, expect)


@pytest.mark.parametrize(
    "kwargs,match",
    [
        ({"harmonics": 0}, "harmonics = 0"),
        ({"harmonics": 201}, "harmonics = 201"),
        ({"harmonics": 7, "samples": 10}, "samples = 10"),
        ({"harmonics": 3, "samples": 2**17}, "samples = 131072"),
    ],
)
def test_invalid_arguments_name_the_argument(kwargs, match):
    with pytest.raises(ValueError, match=match):
        qf.frf(ISO, 1e-3, omega=WINDOW, **kwargs)


# -- Hill against the monodromy matrix of the event-located time integrator --------------------


def _period_map(iso, Z, w, s0):
    """One forcing period from state s0 = (u, u', w) by the separately written event-located
    integrator of tests/_eventint.py (solve_ivp per mode, restarted at each stick/slip event):
    independent of qzsfric's integrator."""
    T = 2 * math.pi / w

    def zdd(t):
        return -Z * w * w * math.sin(w * t)

    out, _ = _eventint.simulate(iso, zdd, T, [T], initial=tuple(s0), rtol=1e-12, atol=1e-16)
    return np.array([out["u"][-1], out["v"][-1], out["w"][-1]])


def test_hill_multipliers_match_the_monodromy_of_qf_simulate():
    """Floquet multipliers exp(lambda T) from Hill (H = 7, AFT Jacobian) against the monodromy
    matrix of a separately written event-located integrator (tests/_eventint.py: located
    stick/slip events, so the saltation at the switches is in the map), by central differences
    of the period map in (u, v, w).

    The state has three components; one multiplier is exactly 1 (the free offset: a constant w
    when stuck, u and w together in stick-slip) and is dropped (the one nearest 1)."""
    iso, Z = ISO, 0.055 * ISO.a
    r = qf.frf(iso, Z, omega=WINDOW, harmonics=7, options=DENSE)
    for target, stable in ((0.08, True), (0.157, True), (0.165, False), (0.3, True)):
        cand = [
            i
            for i in range(len(r.omega))
            if r.stable[i] == stable and abs(r.Omega[i] - target) < 0.005
        ]
        top = max(r.T_abs[i] for i in cand)
        i = min((i for i in cand if r.T_abs[i] > 0.8 * top), key=lambda i: abs(r.Omega[i] - target))
        w = r.omega[i]
        s0 = np.array(_initial_state(iso, Z, r, i))
        scale = np.array([Z, Z * w, Z])
        mono = np.zeros((3, 3))
        for j in range(3):
            h = 1e-6 * scale[j]
            sp, sm = s0.copy(), s0.copy()
            sp[j] += h
            sm[j] -= h
            mono[:, j] = (_period_map(iso, Z, w, sp) - _period_map(iso, Z, w, sm)) / (2 * h)
        mu = np.linalg.eigvals(mono)
        mu = np.delete(mu, np.argmin(np.abs(mu - 1)))
        mu_m = np.sort(np.abs(mu))
        mu_h = np.sort(np.abs(np.exp(r.floquet[i] * 2 * math.pi / w)))
        print(
            f"Omega {r.Omega[i]:.4f} stuck {r.stuck[i]}: monodromy {mu_m}, Hill {mu_h}, "
            f"accuracy {r.hill_accuracy[i]:.1e}"
        )
        assert (mu_m.max() < 1) == stable == (mu_h.max() < 1)
        print("relative", mu_h / mu_m - 1)
        if r.stuck[i]:
            # smooth (stuck) points: both multipliers, measured 8.5e-8, 1.5e-6 and 7.8e-9
            # relative at Omega 0.079, 0.165, 0.300 (central differences with h = 1e-6 of
            # solve_ivp at rtol 1e-12 are good to ~1e-7; H = 7 truncation); asserted 1e-5
            np.testing.assert_allclose(mu_h, mu_m, rtol=1e-5)
            # the sibling indicator: measured 3.2e-5, 2.9e-7, 1e-14
            assert r.hill_accuracy[i] < 1e-4
        else:
            # stick-slip: the dominant multiplier (which decides stability) agrees to the H = 7
            # truncation, whose error varies smoothly along the stable stick-slip stretch (measured
            # +6.4 % at Omega 0.145, through 0 near 0.158, -3.9 % at 0.170, about 0.5 % per 0.001
            # of Omega near 0.157); at the point nearest Omega 0.157 (within 0.0004 of it on this
            # branch) measured 0.79 %, asserted 1 %. The second one is ~0 in the time domain (the
            # slip erases w) and Hill's smooth-basis approximation of it is poor, which the
            # indicator flags
            assert abs(mu_h[-1] / mu_m[-1] - 1) < 0.01
            assert r.hill_accuracy[i] > 0.1
            # while the dominant exponent's own indicator stays small (measured 1.07e-2)
            print("dominant accuracy", r.hill_accuracy_dominant[i])
            assert r.hill_accuracy_dominant[i] < 0.02


def test_residual_is_continuous_along_a_branch_with_tiny_slip_arcs():
    """The AFT residual must be continuous (only its Jacobian may jump where a sample changes
    stick/slip state). Slip force 2 N puts the jump-down fold where the slip arcs are shorter
    than a sample spacing. Regression: before the start of the march was visited last, a slip
    arc ending at the global maximum without containing a sample lost its kink correction, R
    jumped by ~7e-10 kv Z when the arc grew past a sample, and Newton stalled there (step
    underflow at 64 and 128 samples: the completion asserted below)."""
    iso = ISO.replace(slip_force=2.0)
    Z = 0.055 * iso.a
    for n in (64, 128):
        r = qf.frf(iso, Z, omega=WINDOW, harmonics=7, samples=n)
        assert r.status == "complete", r.message
        assert len(r.jump_down) == 1 and abs(r.jump_down[0] / WN - 0.12574) < 2e-4
        q = r.coefficients
        for i in range(0, len(q) - 1, 3):
            dq = q[i + 1] - q[i]
            dq /= np.abs(dq).max()
            r0, j0, _ = mhb_residual(iso, Z, q[i], r.omega[i], 7, samples=n)
            s = 1e-10 * Z
            r1, _, _ = mhb_residual(iso, Z, q[i] + s * dq, r.omega[i], 7, samples=n)
            # first-order model: the mismatch is bounded by the Jacobian's own jump when a
            # sample switches within s (<= ~1e-2 kv; measured 2e-3 kv) times s, plus rounding
            # (1e-13 kv Z); a value jump like the old 7e-10 kv Z fails this by 100x
            mismatch = np.abs(r1 - r0 - j0[:, :-1] @ (s * dq)).max()
            assert mismatch <= 0.05 * iso.kv * s + 1e-13 * iso.kv * Z, (i, r.Omega[i], mismatch)


def test_undamped_stuck_points_are_marginal_with_many_harmonics():
    # c = 0: a fully stuck solution is conservative, its Floquet exponents have Re = 0 up to the
    # eigenvalue rounding (MARGINAL_TOL = 1e-9 omega); stick-slip points dissipate (Re < 0)
    iso = ISO.replace(zeta=0.0)
    r = qf.frf(iso, 0.055 * iso.a, omega=WINDOW, harmonics=7)
    assert r.status == "complete"
    assert r.marginal.any()
    assert r.stuck[r.marginal].all()
    assert not r.marginal[~r.stuck].any()
    # stuck and stable <=> marginal (unstable stuck points on the middle branch have Re > 0)
    assert (r.marginal == (r.stuck & r.stable)).all()


def test_window_starting_inside_the_hysteresis_region_keeps_every_branch():
    # At Omega = 0.3 the frictionless isolator has three solutions; starting on the lower one,
    # the branch is also traced backwards through the jump-up fold (below the window) and along
    # the upper branch, which folds far beyond the window: the same folds as from Omega = 0.02
    iso = ISO.without_friction()
    Z = 0.055 * iso.a
    r = qf.frf(iso, Z, omega=(0.3 * WN, 0.5 * WN), harmonics=5)
    ref = qf.frf(iso, Z, omega=WINDOW, harmonics=5)
    assert r.status == "complete", r.message
    assert len(r.jump_up) == 1 and r.jump_up[0] < 0.3 * WN
    assert len(r.jump_down) == 1 and r.jump_down[0] > 0.5 * WN
    # refined folds located to ~1e-11 in the scaled arc length on both runs
    np.testing.assert_allclose(sorted(r.folds), sorted(ref.folds), rtol=1e-8)
    # three solutions at Omega = 0.4 on the branch (sign changes of omega - 0.4 omega_n)
    s = np.sign(r.omega - 0.4 * WN)
    assert np.count_nonzero(s[1:] != s[:-1]) == 3


def test_helpers_validate_their_arguments():
    with pytest.raises(ValueError, match="harmonics = "):
        qf.harmonic_convergence(ISO, 1e-3, WINDOW, harmonics=[3, 1])
    with pytest.raises(ValueError, match="omega = "):
        hill(ISO, -1.0, np.eye(3), 1)
    with pytest.raises(ValueError, match="jacobian"):
        hill(ISO, 10.0, np.full((3, 3), np.nan), 1)
    with pytest.raises(ValueError, match="jac"):
        hill(ISO, 10.0, np.eye(4), 1)  # full set 0..1 has 3 unknowns
    with pytest.raises(ValueError, match="q has 3 coefficients"):
        element_march(ISO, 1e-3, [1e-3, 0.0, 0.0], 1)
    with pytest.raises(ValueError, match="q = 3"):
        mhb_residual(ISO, 1e-3, [1e-3, 0.0, 0.0], 10.0, 1)


def test_aft_corners_fall_on_the_closed_form_kinks_at_h1():
    # One harmonic by AFT inserts its slip corners where the closed form puts its kinks U = d:
    # the same points flagged, stuck there (the element reaches d without slipping) with the
    # arriving side's stability, at the same omega to rounding (measured within 1 ulp; asserted
    # 1e-12: at the corner the force is the spring's alone, so the AFT has no sampling error),
    # and the same special points in the same order with the same smoothness
    iso = ISO.replace(slip_force=5.0)
    z = 0.035 * iso.a
    window = (0.02 * WN, 0.6 * WN)
    hb = qf.frf(iso, z, omega=window)
    mh = qf.frf(iso, z, omega=window, harmonics=1, aft=True)
    assert hb.kink.sum() == mh.kink.sum() == 2
    np.testing.assert_allclose(mh.omega[mh.kink], hb.omega[hb.kink], rtol=1e-12)
    assert mh.stuck[mh.kink].all() and hb.stuck[hb.kink].all()
    np.testing.assert_array_equal(mh.stable[mh.kink], hb.stable[hb.kink])
    assert [(s.kind, s.smooth) for s in mh.special] == [(s.kind, s.smooth) for s in hb.special]
    for a, b in zip(mh.special, hb.special, strict=True):
        if not b.smooth:
            assert abs(a.omega / b.omega - 1) < 1e-12


def test_start_near_a_superharmonic_resonance_comes_from_fewer_orders():
    """Z = 5.6 mm with w_min = 0.3 omega_n on the linear-spring Jenkins element: the third
    harmonic (0.9 omega_n) is near resonance and the H = 7 start from the single-harmonic
    solution does not converge (the damped Newton stalls at a residual of 5e-3 kv Z). The start
    then comes from the solution without the highest order (H = 5, itself started from H = 1).
    Its start point against the brute-force steady state (RK4 with a return-mapping element,
    500 steps per period, from the start point's state): T_abs and T_abs_pp to 1e-3, the bound
    of the other Jenkins comparisons (H = 7 truncation, reference steps, AFT sampling; measured
    1.0e-5 and 1.7e-4)."""
    iso = LIN_JENKINS
    wn = iso.omega_n
    Z = 5.6e-3
    r = qf.frf(iso, Z, omega=(0.3 * wn, 2.5 * wn), harmonics=7)
    assert r.status == "complete"
    i0 = int(np.argmin(np.abs(r.omega - 0.3 * wn)))
    assert r.omega[i0] == pytest.approx(0.3 * wn, rel=1e-14) and r.stable[i0]
    idx, e1, epp = _compare(iso, Z, r, [0.3])
    print("start index", i0, "compared", idx, "T_abs rel err", e1, "T_abs_pp rel err", epp)
    assert idx[0] == i0
    assert np.abs(e1).max() < 1e-3 and np.abs(epp).max() < 1e-3, (e1, epp)


def test_slip_phases_per_period_against_the_element_march():
    """``slip_phases``: 0 where stuck, else the stick -> slip transitions per period of the
    balance's own motion, counted independently here by the return mapping of the element on a
    fine grid of that motion (2^14 points, three periods from w = 0). At H = 1 the closed-form
    branch has 2 wherever it slips."""
    iso = qf.Isolator.paper()
    z = 0.055 * iso.a
    r1 = qf.frf(iso, z, omega=(0.05 * iso.omega_n, 1.5 * iso.omega_n), warn=False)
    assert set(np.unique(r1.slip_phases)) == {0, 2}
    assert np.array_equal(r1.slip_phases == 0, r1.stuck)
    r = qf.frf(iso, z, omega=(0.05 * iso.omega_n, 1.5 * iso.omega_n), harmonics=7, warn=False)
    assert np.array_equal(r.slip_phases == 0, r.stuck)
    d = iso.slip_deflection
    seen = set()
    for i in range(0, len(r.omega), 7):
        th, _, u = r.time_signal(i, 1 << 14)
        w, slip, count = 0.0, False, 0
        for period in range(3):
            for uj in u:
                s = uj - w
                now = abs(s) > d
                if now:
                    w = uj - math.copysign(d, s)
                    count += period == 2 and not slip
                slip = now
        assert r.slip_phases[i] == count, (i, r.Omega[i], r.slip_phases[i], count)
        seen.add(count)
    assert {0, 2} <= seen, seen
