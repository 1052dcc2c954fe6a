"""Frequency response by single-harmonic balance: checks against independent computations.

Independent references: the closed-form linear transmissibility; a numpy/scipy residual of the
frictionless QZS isolator (f_s by scipy quad) solved by multi-start scipy.optimize.root; the
time-domain projection of the equation of motion with the element's steady loop; finite
differences; numpy.roots of the Hill quartic; scipy.optimize.fsolve on the fold conditions.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
import qzsfric as qf
from qzsfric.continuation import correct, residual
from qzsfric.stability import hill_quartic
from scipy import integrate, optimize

ISO = qf.Isolator.paper()
WN = ISO.omega_n
WINDOW = (0.02 * WN, 0.6 * WN)


@pytest.fixture(scope="module")
def paper_frfs():
    return {z: qf.frf(ISO, z * ISO.a, omega=WINDOW) for z in (0.035, 0.045, 0.055, 0.065)}


@pytest.fixture(scope="module")
def qzs_frf():
    return qf.frf(ISO.without_friction(), 0.055 * ISO.a, omega=WINDOW)


# -- linear isolator ------------------------------------------------------------------------


def test_linear_isolator_matches_closed_form():
    iso = ISO.linear()
    Z = 1e-3
    r = qf.frf(iso, Z, omega=(0.1 * WN, 3.0 * WN))
    assert r.status == "complete"
    w = r.omega
    k, m, c = iso.kv, iso.m, iso.c
    den = np.hypot(k - m * w**2, c * w)
    T_abs = np.hypot(k, c * w) / den
    T_rel = m * w**2 / den
    # Newton stops after a step <= 1e-10 (scaled); for a linear residual the next iterate is
    # exact to rounding: measured 1.2e-14 (T_abs) and 1.5e-14 (T_rel) over the 1154 points,
    # asserted 5e-14.
    np.testing.assert_allclose(r.T_abs, T_abs, rtol=5e-14, atol=0)
    np.testing.assert_allclose(r.T_rel, T_rel, rtol=5e-14, atol=0)
    assert r.folds == []
    assert r.stable.all() and not r.marginal.any() and r.stuck.all()
    assert r.omega[0] == pytest.approx(0.1 * WN) and r.omega[-1] > 3.0 * WN
    # the peak of T_abs is at omega_n sqrt(sqrt(1 + 8 zeta^2) - 1) / (2 zeta) (closed form)
    z = iso.zeta
    w_pk = WN * math.sqrt(math.sqrt(1 + 8 * z * z) - 1) / (2 * z)
    pk = r.peak("abs")
    assert pk is not None and abs(pk.omega - w_pk) < 1e-8 * WN
    # and T_rel peaks at omega_n / sqrt(1 - 2 zeta^2). The refined points' T_abs / T_rel (what
    # peak(), the CLI and reproduce report) against the closed forms at their own omega:
    # measured <= 4.4e-16 relative, asserted 1e-13.
    pr = r.peak("rel")
    assert pr is not None and abs(pr.omega - WN / math.sqrt(1 - 2 * z * z)) < 1e-8 * WN
    assert r.special, "no special points"
    for s in r.special:
        den = math.hypot(k - m * s.omega**2, c * s.omega)
        assert s.T_abs == pytest.approx(math.hypot(k, c * s.omega) / den, rel=1e-13), s
        assert s.T_rel == pytest.approx(m * s.omega**2 / den, rel=1e-13), s
        assert s.Omega == pytest.approx(s.omega / WN, rel=1e-15)
    # the peak value itself: 1/(2 zeta) at resonance to O(zeta^2), exactly from the closed form
    den = math.hypot(k - m * w_pk**2, c * w_pk)
    assert pk.T_abs == pytest.approx(math.hypot(k, c * w_pk) / den, rel=1e-13)
    # Floquet exponents of a linear system: Re = -c / (2 m) at every point
    np.testing.assert_allclose(r.floquet.real, -c / (2 * m), rtol=1e-8)


# -- residual and Jacobian ------------------------------------------------------------------


def _projected_residual(iso, Z, Xs, Xc, w, n=4000):
    """m x'' + c (x' - z') + F(u) projected on sin/cos, F from the element's steady loop."""
    p, q = Xs - Z, Xc
    U = math.hypot(p, q)
    phi = math.atan2(q, p)
    th = 2 * np.pi * (np.arange(n) + 0.5) / n
    # F at psi = th + phi by periodic interpolation of a fine steady loop
    _, F_loop = qf.hysteresis_loop(iso, U, n=n + 1)
    psi = np.linspace(0, 2 * np.pi, n + 1)
    F = np.interp(np.mod(th + phi, 2 * np.pi), psi, F_loop)
    e = (
        -iso.m * w**2 * (Xs * np.sin(th) + Xc * np.cos(th))
        + iso.c * w * (p * np.cos(th) - q * np.sin(th))
        + F
    )
    return np.array([2 * np.mean(e * np.sin(th)), 2 * np.mean(e * np.cos(th))])


@pytest.mark.parametrize("du,dv,W", [(0.3, 0.2, 0.15), (1.7, -0.8, 0.17), (-3.0, 2.0, 0.4)])
def test_residual_matches_time_domain_projection(du, dv, W):
    Z = 0.055 * ISO.a
    d = ISO.slip_deflection
    Xs, Xc, w = Z + du * d, dv * d, W * WN
    R, _, U = residual(ISO, Z, Xs, Xc, w)
    ref = _projected_residual(ISO, Z, Xs, Xc, w)
    # linear interpolation of a loop sampled at 4000 points: O(h^2) ~ 1e-7 of the force scale
    np.testing.assert_allclose(R, ref, atol=1e-5 * ISO.kv * Z)


@pytest.mark.parametrize(
    "iso", [ISO, ISO.without_friction(), ISO.linear(), ISO.replace(kv=3e4, L0=0.11, kh=5e3)]
)
@pytest.mark.parametrize("du,dv,W", [(0.3, 0.2, 0.15), (1.7, -0.8, 0.17), (-3.0, 2.0, 0.4)])
def test_jacobian_matches_finite_differences(iso, du, dv, W):
    Z = 0.045 * iso.a
    d = iso.slip_deflection if iso.has_friction else 0.01
    x = np.array([Z + du * d, dv * d, W * iso.omega_n])
    _, J, U = residual(iso, Z, *x)
    assert abs(U - d) > 0.05 * d  # away from the kink, where J is discontinuous
    for j, h in enumerate([1e-6 * d, 1e-6 * d, 1e-6 * iso.omega_n]):
        xp, xm = x.copy(), x.copy()
        xp[j] += h
        xm[j] -= h
        fd = (residual(iso, Z, *xp)[0] - residual(iso, Z, *xm)[0]) / (2 * h)
        # central differences: truncation ~1e-12, rounding ~eps |R|/h ~ 1e-9 of kv
        np.testing.assert_allclose(J[:, j], fd, rtol=1e-6, atol=1e-6 * iso.kv)


def test_one_sided_jacobians_at_the_kink():
    Z = 0.055 * ISO.a
    d = ISO.slip_deflection
    # a point with U = d exactly, phase 0.7 rad
    Xs, Xc, w = Z + d * math.cos(0.7), d * math.sin(0.7), 0.16 * WN
    _, Js, _ = residual(ISO, Z, Xs, Xc, w, side="stuck")
    _, Jp, _ = residual(ISO, Z, Xs, Xc, w, side="slip")
    e = np.array([math.cos(0.7), math.sin(0.7)])  # direction of growing U
    jump = np.linalg.norm((Jp - Js)[:, :2] @ e)
    assert jump > 0.1 * ISO.slip_force / d  # df_c/dU jumps by 4 slip_force / (pi d)
    r0 = residual(ISO, Z, Xs, Xc, w)[0]
    for sign, J in ((-1, Js), (1, Jp)):
        errs = []
        for h in (1e-6 * d, 1e-8 * d):
            # one-sided difference along the U direction, into the given side
            r1 = residual(ISO, Z, Xs + sign * h * e[0], Xc + sign * h * e[1], w)[0]
            errs.append(np.linalg.norm(J[:, :2] @ e - (r1 - r0) / (sign * h)))
        # into the slip side f_s has a (U - d)^(3/2) term, so the one-sided difference has an
        # O(sqrt(h)) error: 1e-8 d must already be within 1 % of the jump, and shrinking.
        assert errs[1] < 0.01 * jump and errs[1] <= errs[0] + 1e-9 * ISO.kv, (sign, errs, jump)


# -- frictionless QZS: multi-start root search vs the branch --------------------------------


def _qzs_residual(iso, Z, w):
    """Independent numpy/scipy residual of the frictionless isolator (f_s by scipy quad)."""

    k0 = iso.kv + iso.kh * (1 - iso.L0 / iso.a)

    def g(s):
        # (kv + kh (1 - L0/r)) s rewritten as s (k0 + kh L0 s^2 / (a r (r + a))), r = |(s, a)|:
        # the textbook form cancels at exact QZS for small s
        r = math.hypot(s, iso.a)
        return s * (k0 + iso.kh * iso.L0 * s * s / (iso.a * r * (r + iso.a)))

    def fs(U):
        if U == 0.0:
            return 0.0
        val, _ = integrate.quad(
            lambda p: g(U * math.sin(p)) * math.sin(p),
            0,
            math.pi / 2,
            epsabs=1e-16 * iso.kv * Z,
            epsrel=1e-13,
        )
        return 4 / math.pi * val

    m, c = iso.m, iso.c

    def R(x):
        Xs, Xc = x
        p, q = Xs - Z, Xc
        U = math.hypot(p, q)
        f = fs(U)
        Fs, Fc = (f * p / U, f * q / U) if U > 0 else (0.0, 0.0)
        return [
            (-m * w * w * Xs - c * w * Xc + Fs) / (iso.kv * Z),
            (-m * w * w * Xc + c * w * p + Fc) / (iso.kv * Z),
        ]

    return R


def _branch_solutions(r, w):
    """All points of the continued branch at frequency w, polished at fixed omega."""
    om = r.omega
    out = []
    scale = 1.0  # corrector unknowns y = (Xs/Z, Xc/Z, omega/scale); constraint omega = w
    for k in np.flatnonzero((om[:-1] - w) * (om[1:] - w) <= 0):
        f = (w - om[k]) / (om[k + 1] - om[k])
        xs = r.Xs[k] + f * (r.Xs[k + 1] - r.Xs[k])
        xc = r.Xc[k] + f * (r.Xc[k + 1] - r.Xc[k])
        y, _, ok, _, _ = correct(r.iso, r.Z, [xs / r.Z, xc / r.Z, w / scale], [0, 0, 1], scale)
        assert ok
        x = y[:2] * r.Z
        # a branch point exactly at w (the start) touches two intervals: count it once
        if not any(np.linalg.norm(x - o) < 1e-9 * r.Z for o in out):
            out.append(x)
    return out


@pytest.mark.parametrize("W", [0.05, 0.11, 0.13, 0.3, 0.59])
def test_frictionless_multistart_roots_lie_on_the_branch_and_vice_versa(qzs_frf, W):
    r = qzs_frf
    iso, Z, w = r.iso, r.Z, W * WN
    R = _qzs_residual(iso, Z, w)
    found = []
    rng = np.random.default_rng(1)
    # starts: amplitudes from 0.1 Z to 40 Z (the upper branch peaks near 30 Z), all phases
    for amp in np.geomspace(0.1, 40, 14):
        for ph in np.linspace(0, 2 * np.pi, 10, endpoint=False) + rng.uniform(0, 0.3):
            x0 = [Z + amp * Z * math.cos(ph), amp * Z * math.sin(ph)]
            sol = optimize.root(R, x0, method="hybr", options={"xtol": 1e-13})
            if sol.success and np.max(np.abs(R(sol.x))) < 1e-10:
                if not any(np.linalg.norm(sol.x - f) < 1e-6 * Z for f in found):
                    found.append(sol.x)
    on_branch = _branch_solutions(r, w)
    assert len(found) >= 1
    # every root found lies on the branch ... (quad relative accuracy 1e-13 and root xtol 1e-13
    # leave ~1e-9 Z; 1e-7 Z is far below the distance between distinct solutions, >0.1 Z)
    for f in found:
        dist = min(np.linalg.norm(f - b) for b in on_branch)
        assert dist < 1e-7 * Z, (W, f / Z, [b / Z for b in on_branch])
    # ... and every branch point at this frequency is a root of the independent residual
    for b in on_branch:
        assert np.max(np.abs(R(b))) < 1e-9
        assert min(np.linalg.norm(f - b) for f in found) < 1e-7 * Z, (W, b / Z)
    expected = 1 if W < 0.1145 else 3  # jump-up fold at 0.1145, jump-down at 0.914
    assert len(on_branch) == expected


def test_frictionless_branch_follows_the_fold_beyond_the_window(qzs_frf):
    r = qzs_frf
    assert r.status == "complete"
    down, up = r.jump_down, r.jump_up
    assert len(down) == 1 and len(up) == 1
    assert down[0] > WINDOW[1]  # the upper branch folds far beyond the window ...
    assert WINDOW[0] < up[0] < WINDOW[1]  # ... and the lower branch comes back into it
    assert r.omega[-1] > WINDOW[1] and r.domega_ds[-1] > 0


def test_smooth_folds_solve_the_fold_conditions(qzs_frf):
    r = qzs_frf
    iso, Z = r.iso, r.Z
    for s in r.special_of("fold_jump_down", "fold_jump_up"):

        def F(x):
            R, J, _ = residual(iso, Z, x[0] * Z, x[1] * Z, x[2] * WN)
            return [R[0] / (iso.kv * Z), R[1] / (iso.kv * Z), np.linalg.det(J[:, :2]) / iso.kv**2]

        x = optimize.fsolve(F, [s.Xs / Z, s.Xc / Z, s.Omega], xtol=1e-14)
        assert np.max(np.abs(F(x))) < 1e-10
        assert abs(x[2] - s.Omega) < 1e-8, (s.kind, x[2], s.Omega)


# -- friction isolator: the paper's stick-slip ranges ---------------------------------------


# The paper's ranges (sec 3 for 0.035 and 0.055, sec 4.1 / Fig 9b for 0.045 and 0.065) and
# ours (slip onset and end located to 1e-11 in U, see below). Measured differences in Omega,
# ours minus the paper's (lower, upper end): 0.035: -0.0018, -0.0020; 0.045: +0.0014, -0.0012;
# 0.055: -0.0004, +0.0004; 0.065: -0.0052, +0.0011. The paper read them off its plots, to
# about 0.002-0.0025 (asserted: 0.0025). The 0.065 lower end is the exception: the paper takes
# the range from Fig 9b "where the results for QZS dry friction isolator and the QZS isolator
# are split", and the curves part smoothly at the slip onset (U = d): they differ by 0.02 %
# at our onset 0.1408, 0.8 % at 0.142 and 3.5 % at the paper's 0.146 (checked below).
@pytest.mark.parametrize(
    "zhat,lo,hi,tol_lo",
    [
        (0.035, 0.161, 0.164, 0.0025),
        (0.045, 0.148, 0.176, 0.0025),
        (0.055, 0.145, 0.183, 0.0025),
        (0.065, 0.146, 0.191, 0.006),
    ],
)
def test_paper_stick_slip_ranges_on_the_upper_branch(paper_frfs, zhat, lo, hi, tol_lo):
    r = paper_frfs[zhat]
    assert r.status == "complete"
    ext = r.slip_extents
    assert len(ext) == 1
    assert abs(ext[0][0] / WN - lo) < tol_lo and abs(ext[0][1] / WN - hi) < 0.0025, ext[0]
    # the stretch is on the upper branch: entered before the jump-down fold
    onset = r.special_of("slip_onset")[0]
    assert onset.index < r.special_of("fold_jump_down")[0].index
    if zhat == 0.065:
        # why the paper's lower end is later: the frictionless QZS curve (the same Z) is within
        # 0.1 % of ours at our onset and 2-5 % apart only at the paper's 0.146
        q = qf.frf(ISO.without_friction(), r.Z, omega=WINDOW)
        kq = q.special_of("fold_jump_down")[0].index
        kf = r.special_of("fold_jump_down")[0].index

        def gap(om):
            tf = np.interp(om, r.Omega[: kf + 1], r.T_abs[: kf + 1])
            tq = np.interp(om, q.Omega[: kq + 1], q.T_abs[: kq + 1])
            return abs(tf / tq - 1)

        assert gap(onset.Omega) < 1e-3 and 0.02 < gap(lo) < 0.05, (gap(onset.Omega), gap(lo))


def test_slip_kinks_are_located_exactly(paper_frfs):
    r = paper_frfs[0.055]
    d = ISO.slip_deflection
    for s in r.special_of("slip_onset", "slip_end"):
        assert abs(s.U - d) < 1e-11 * d
        R, _, _ = residual(ISO, r.Z, s.Xs, s.Xc, s.omega)
        assert np.max(np.abs(R)) < 1e-9 * ISO.kv * r.Z
    # the slipping points are exactly those between onset and end
    on, end = r.special_of("slip_onset")[0].index, r.special_of("slip_end")[0].index
    slipping = np.flatnonzero(~r.stuck)
    assert slipping.min() == on + 1 and slipping.max() == end - 1


def test_non_smooth_fold_at_the_kink(paper_frfs):
    # Zhat 0.045: the upper branch turns back exactly where it re-sticks (non-smooth fold)
    r = paper_frfs[0.045]
    f = r.special_of("fold_jump_down")[0]
    assert not f.smooth
    k = f.index
    assert r.kink[k] and abs(r.U[k] - ISO.slip_deflection) < 1e-11 * ISO.slip_deflection
    # omega is a strict local maximum along the branch there
    assert r.omega[k] > r.omega[k - 1] and r.omega[k] > r.omega[k + 1]


def test_special_points_are_solutions_and_report_their_own_transmissibility(paper_frfs):
    """Every refined special point (what peak(), the CLI's special_points.json and reproduce
    report): (Xs, Xc, omega) solves the independent time-domain projection of the equation of
    motion (the steady loop of the return-mapping-verified element, projected on sin/cos), and
    T_abs, T_rel, U, Omega are |X|/Z, |X - Z|/Z, |X - Z|, omega/omega_n of those coordinates
    (eqs 29-30). A 1 % error in any field fails."""
    worst = 0.0
    for r in paper_frfs.values():
        assert len(r.special) >= 6
        for s in r.special:
            assert s.refined, s
            U = math.hypot(s.Xs - r.Z, s.Xc)
            assert s.T_abs == pytest.approx(math.hypot(s.Xs, s.Xc) / r.Z, rel=1e-14), s
            assert s.T_rel == pytest.approx(U / r.Z, rel=1e-14), s
            assert s.U == pytest.approx(U, rel=1e-14), s
            assert s.Omega == pytest.approx(s.omega / WN, rel=1e-15), s
            R = _projected_residual(ISO, r.Z, s.Xs, s.Xc, s.omega, n=20000)
            worst = max(worst, np.abs(R).max() / (ISO.m * s.omega**2 * math.hypot(s.Xs, s.Xc)))
    # The projection's own error (linear interpolation of the loop, 20000 points) is
    # ~1e-8 of the inertia force; measured max 1.2e-8. A 1 % error in Xs or Xc gives ~1e-2.
    print("special points: max projected residual / (m omega^2 |X|)", worst)
    assert worst < 1e-7, worst


def test_peak_is_refined(paper_frfs):
    for r in paper_frfs.values():
        for kind, T in (("abs", r.T_abs), ("rel", r.T_rel)):
            pk = r.peak(kind)
            val = pk.T_abs if kind == "abs" else pk.T_rel
            assert val >= T[r.in_window].max() - 1e-12


# -- Hill's method --------------------------------------------------------------------------


@pytest.mark.parametrize("which", [0.035, 0.045, 0.055, 0.065, "qzs"])
def test_unstable_exactly_between_jump_down_and_jump_up(paper_frfs, qzs_frf, which):
    r = qzs_frf if which == "qzs" else paper_frfs[which]
    (down,) = r.special_of("fold_jump_down")
    (up,) = r.special_of("fold_jump_up")
    idx = np.arange(len(r.omega))
    between = (idx > down.index) & (idx <= up.index)
    np.testing.assert_array_equal(~r.stable, between)
    # stability changes are found at the folds
    for kind, fold in (("stability_loss", down), ("stability_gain", up)):
        (s,) = r.special_of(kind)
        assert abs(s.omega - fold.omega) < 1e-8 * WN


def test_floquet_exponents_match_numpy_roots(paper_frfs):
    """Consistency check, not validation: the package's own Hill quartic (built from its own
    Jacobian) solved by numpy.roots against floquet_exponents' root finder. Hill's stability is
    validated independently by the closed-form exponents of the linear isolator
    (test_linear_isolator_matches_closed_form), the fold theory (unstable exactly between the
    folds) and the time domain (test_hill_unstable_middle_branch_leaves_in_the_time_domain)."""
    r = paper_frfs[0.055]
    for k in range(0, len(r.omega), 37):
        _, J, _ = residual(ISO, r.Z, r.Xs[k], r.Xc[k], r.omega[k])
        ex, roots = qf.floquet_exponents(ISO, r.omega[k], J)
        ref = np.roots(hill_quartic(ISO, r.omega[k], J))
        for z in roots:
            assert np.min(np.abs(ref - z)) < 1e-7 * r.omega[k]
        ref = ref[np.argsort(np.abs(ref.imag))][:2]
        assert max(ref.real) == pytest.approx(ex[0].real, abs=1e-7 * r.omega[k])
        assert (max(ref.real) < 0) == r.stable[k]


def test_undamped_stuck_points_are_marginal():
    iso = ISO.replace(zeta=0.0)
    r = qf.frf(iso, 0.055 * iso.a, omega=WINDOW)
    assert r.status == "complete"
    assert r.marginal.any()
    # marginal only where stuck (slip dissipates: Re < 0), and exactly Re = 0 there
    assert not (r.marginal & ~r.stuck).any()
    assert np.all(r.floquet[r.marginal].real == 0.0)
    # slipping points on the upper branch (before the jump-down fold) are asymptotically stable
    (down,) = r.special_of("fold_jump_down")
    upper_slip = ~r.stuck & (np.arange(len(r.omega)) <= down.index)
    assert upper_slip.any()
    assert np.all(r.floquet[upper_slip].real.max(axis=1) < 0)


# -- API, validation and bounds -------------------------------------------------------------


def test_result_fields_and_dataframe(paper_frfs):
    r = paper_frfs[0.055]
    n = len(r.omega)
    for name in ("omega", "Omega", "T_abs", "T_rel", "T_abs_pp", "T_rel_pp", "stable", "stuck"):
        assert getattr(r, name).shape == (n,)
    np.testing.assert_array_equal(r.T_abs_pp, r.T_abs)
    np.testing.assert_allclose(r.Omega, r.omega / WN)
    np.testing.assert_allclose(r.T_rel, np.hypot(r.Xs - r.Z, r.Xc) / r.Z)
    df = r.to_dataframe()
    assert len(df) == n and {"omega", "T_abs", "stable", "stuck"} <= set(df.columns)
    assert all(isinstance(w, float) for w in r.folds) and len(r.folds) == 2


def test_plot_draws_unstable_distinctly(paper_frfs):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots()
    paper_frfs[0.055].plot(ax=ax, kind="rel")
    styles = {ln.get_linestyle() for ln in ax.get_lines()}
    assert "--" in styles and "-" in styles
    assert len(ax.patches) == 1  # the stick-slip shading
    plt.close(fig)
    with pytest.raises(ValueError, match="kind"):
        paper_frfs[0.055].plot(kind="phase")


@pytest.mark.parametrize(
    "kwargs,match",
    [
        ({"Z": 0.0}, "Z = 0.0"),
        ({"Z": math.nan}, "Z = nan"),
        ({"Z": -1e-3}, "Z = -0.001"),
        ({"omega": (10.0, 5.0)}, "omega = (10.0, 5.0"),
        ({"omega": (0.0, 5.0)}, "omega = (0.0, 5.0"),
        ({"omega": (1.0, math.inf)}, "omega = (1.0, inf"),
        ({"omega": 3.0}, "omega = 3.0"),
        ({"harmonics": 0}, "harmonics = 0"),
    ],
)
def test_invalid_arguments_name_the_argument(kwargs, match):
    args = {"Z": 1e-3, "omega": WINDOW} | kwargs
    with pytest.raises(ValueError, match=match.replace("(", r"\(")):
        qf.frf(ISO, args["Z"], omega=args["omega"], harmonics=kwargs.get("harmonics", 1))


def test_point_cap_warns_and_returns():
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        r = qf.frf(ISO, 0.055 * ISO.a, omega=WINDOW, options=qf.ContinuationOptions(max_points=30))
    assert r.status == "point_cap" and len(r.omega) == 30
    assert any(issubclass(x.category, qf.FRFWarning) and "max_points" in str(x.message) for x in w)


def test_options_are_validated():
    with pytest.raises(ValueError, match="ds_initial"):
        qf.ContinuationOptions(ds_initial=1.0, ds_max=0.1)
    with pytest.raises(ValueError, match="max_points"):
        qf.ContinuationOptions(max_points=1)


# -- windows that start inside the hysteresis region, tiny windows, unbounded response ------


def _multistart(iso, Z, w):
    R = _qzs_residual(iso, Z, w)
    found = []
    for amp in np.geomspace(0.1, 40, 14):
        for ph in np.linspace(0, 2 * np.pi, 10, endpoint=False):
            x0 = [Z + amp * Z * math.cos(ph), amp * Z * math.sin(ph)]
            sol = optimize.root(R, x0, method="hybr", options={"xtol": 1e-13})
            if sol.success and np.max(np.abs(R(sol.x))) < 1e-10:
                if not any(np.linalg.norm(sol.x - f) < 1e-6 * Z for f in found):
                    found.append(sol.x)
    return found


def test_window_starting_inside_the_hysteresis_region_keeps_every_branch():
    # At Omega = 0.3 the frictionless isolator has three solutions; starting there on the lower
    # one, the branch must also be traced backwards through the jump-up fold (below the window)
    # and the upper branch, which folds far beyond the window.
    iso = ISO.without_friction()
    Z = 0.055 * iso.a
    r = qf.frf(iso, Z, omega=(0.3 * WN, 0.5 * WN))
    assert r.status == "complete"
    assert len(r.jump_up) == 1 and r.jump_up[0] < 0.3 * WN
    assert len(r.jump_down) == 1 and r.jump_down[0] > 0.5 * WN
    for W in (0.3, 0.4, 0.5):
        on_branch = _branch_solutions(r, W * WN)
        found = _multistart(iso, Z, W * WN)
        assert len(on_branch) == len(found) == 3
        for f in found:
            assert min(np.linalg.norm(f - b) for b in on_branch) < 1e-7 * Z


def test_tiny_window_follows_the_fold_far_outside():
    iso = ISO.without_friction()
    r = qf.frf(iso, 0.055 * iso.a, omega=(0.12 * WN, 0.13 * WN))
    assert r.status == "complete"
    np.testing.assert_allclose(
        sorted(r.folds), sorted(qf.frf(iso, 0.055 * iso.a, omega=WINDOW).folds), rtol=1e-9
    )
    assert r.in_window.sum() >= 10  # resolution inside the window


def test_unbounded_undamped_resonance_stops_with_a_clear_status():
    iso = ISO.without_friction().replace(zeta=0.0)
    with pytest.warns(qf.FRFWarning, match="grows without bound"):
        r = qf.frf(iso, 0.055 * iso.a, omega=WINDOW)
    assert r.status == "amplitude_cap"
    assert r.U[-1] > 100 * iso.a
    assert r.marginal.all()  # undamped, always stuck: Re = 0 exactly


def test_start_is_a_genuine_solution_at_w_min():
    # no quasi-static end at exact QZS (ERRATA 16): X/Z is well above 1 at Omega = 0.02
    r = qf.frf(ISO, 0.055 * ISO.a, omega=WINDOW)
    assert r.omega[0] == WINDOW[0]
    R, _, _ = residual(ISO, r.Z, r.Xs[0], r.Xc[0], r.omega[0])
    assert np.max(np.abs(R)) < 1e-12 * ISO.kv * r.Z
    assert 1.2 < r.T_abs[0] < 1.8
    # and it is the only one there (independent multi-start on the frictionless residual;
    # the element is stuck at this amplitude, so friction does not enter)
    assert r.stuck[0]
    found = _multistart(ISO.without_friction(), r.Z, r.omega[0])
    assert len(found) == 1
    assert np.linalg.norm(found[0] - [r.Xs[0], r.Xc[0]]) < 1e-8 * r.Z


def test_bistable_geometry_warns_that_intrawell_motion_is_not_represented():
    iso = ISO.without_friction().replace(L0=0.17)  # k0 = -2500 N/m
    with pytest.warns(qf.FRFWarning, match="bistable"):
        r = qf.frf(iso, 0.3 * iso.a, omega=WINDOW)
    # the symmetric solution about the unstable centre: still genuine harmonic-balance roots
    for k in range(0, len(r.omega), 50):
        R, _, _ = residual(iso, r.Z, r.Xs[k], r.Xc[k], r.omega[k])
        assert np.max(np.abs(R)) < 1e-9 * iso.kv * r.Z


def test_smooth_peaks_solve_the_stationarity_condition(paper_frfs, qzs_frf):
    # along the branch, d(U^2)/ds = 2 (p t_Xs + q t_Xc) with the tangent t = row1 x row2 of the
    # Jacobian; solved independently by fsolve from the reported peak
    cases = [(paper_frfs[0.055], "peak_T_rel"), (qzs_frf, "peak_T_rel"), (qzs_frf, "peak_T_abs")]
    for r, kind in cases:
        iso, Z = r.iso, r.Z
        (s,) = [p for p in r.special_of(kind) if p.smooth]

        def F(x, kind=kind, iso=iso, Z=Z):
            Xs, Xc, w = x[0] * Z, x[1] * Z, x[2] * WN
            R, J, _ = residual(iso, Z, Xs, Xc, w)
            Js = J * np.array([Z, Z, WN])
            t = np.cross(Js[0], Js[1])
            t /= np.linalg.norm(t)
            v = (Xs - Z, Xc) if kind == "peak_T_rel" else (Xs, Xc)
            return [R[0] / (iso.kv * Z), R[1] / (iso.kv * Z), (v[0] * t[0] + v[1] * t[1]) / Z]

        x = optimize.fsolve(F, [s.Xs / Z, s.Xc / Z, s.Omega], xtol=1e-14)
        assert np.max(np.abs(F(x))) < 1e-10
        assert abs(x[2] - s.Omega) < 1e-8, (kind, x[2], s.Omega)


@pytest.mark.parametrize("W", [0.10, 0.13, 0.15, 0.17, 0.183])
def test_friction_multistart_roots_lie_on_the_branch(paper_frfs, W):
    # Coverage of the continuation in the stick-slip range (the residual is the core's own,
    # verified against the time-domain projection above): no isolated solutions are missed.
    r = paper_frfs[0.055]
    Z, w = r.Z, W * WN

    def R(x):
        return residual(ISO, Z, x[0], x[1], w)[0] / (ISO.kv * Z)

    found = []
    for amp in np.geomspace(0.1, 40, 14):
        for ph in np.linspace(0, 2 * np.pi, 10, endpoint=False):
            x0 = [Z + amp * Z * math.cos(ph), amp * Z * math.sin(ph)]
            sol = optimize.root(R, x0, method="hybr", options={"xtol": 1e-13})
            if sol.success and np.max(np.abs(R(sol.x))) < 1e-11:
                if not any(np.linalg.norm(sol.x - f) < 1e-6 * Z for f in found):
                    found.append(sol.x)
    on_branch = _branch_solutions(r, w)
    assert len(found) == len(on_branch) == (1 if W < 0.1145 or W > 0.18343 else 3)
    for f in found:
        assert min(np.linalg.norm(f - b) for b in on_branch) < 1e-7 * Z


def test_first_harmonic_agrees_with_steady_state_time_integration(qzs_frf):
    # The stuck element is the QZS spring itself (slider at rest, no offset), so on stuck
    # branches the friction isolator obeys the smooth ODE m x'' + c (x' - z') + g(x - z) = 0,
    # integrated here with scipy DOP853 from the harmonic-balance state to the steady state.
    # Single-harmonic truncation of the hardening spring: ~2 % on the upper branch (measured
    # 2.1-2.3 %), <0.1 % on the nearly linear lower branch.
    from scipy.integrate import solve_ivp

    r = qzs_frf
    iso, Z = r.iso, r.Z
    k0, kg = iso.k0, iso.kh * iso.L0 / iso.a
    for W, tol in ((0.05, 0.03), (0.3, 0.03), (0.3, 2e-3)):
        w = W * WN
        T = 2 * math.pi / w
        # the upper (largest |X|) or the lower (smallest) stable solution; the middle one is
        # unstable and would not persist in the time domain
        sols = sorted(_branch_solutions(r, w), key=lambda b: np.hypot(*b))
        xs, xc = sols[-1] if tol > 2e-3 else sols[0]

        def f(t, y, w=w):
            x, v = y
            u = x - Z * math.sin(w * t)
            rr = math.hypot(u, iso.a)
            g = u * (k0 + kg * u * u / (rr * (rr + iso.a)))
            return [v, (-iso.c * (v - Z * w * math.cos(w * t)) - g) / iso.m]

        n_settle, n_rec = 60, 2
        sol = solve_ivp(
            f,
            (0, (n_settle + n_rec) * T),
            [xc, w * xs],
            method="DOP853",
            rtol=1e-10,
            atol=1e-12 * Z,
            dense_output=True,
        )
        t = np.linspace(n_settle * T, (n_settle + n_rec) * T, 2000, endpoint=False)
        x = sol.sol(t)[0]
        X1 = math.hypot(2 * np.mean(x * np.sin(w * t)), 2 * np.mean(x * np.cos(w * t)))
        assert abs(X1 / math.hypot(xs, xc) - 1) < tol, (W, X1 / Z, math.hypot(xs, xc) / Z)


def test_every_special_point_is_refined(paper_frfs, qzs_frf):
    for r in [*paper_frfs.values(), qzs_frf]:
        assert r.special and all(s.refined for s in r.special)
    r = qf.frf(ISO, 0.055 * ISO.a, omega=WINDOW, options=qf.ContinuationOptions(refine=False))
    assert any(not s.refined for s in r.special)


def _steady_loop_slip(iso, U, psi):
    """Slip w of the steady stick-slip loop at phase psi of u = U sin psi (0 when stuck)."""
    d = iso.slip_deflection
    if U <= d:
        return 0.0
    w0 = U - d
    psi1 = 1.5 * math.pi - 2 * math.asin(math.sqrt(w0 / U))
    p = (psi - math.pi / 2) % (2 * math.pi) + math.pi / 2  # in [pi/2, 5 pi/2)
    if p <= psi1:
        return w0  # stick after positive slip
    if p <= 1.5 * math.pi:
        return U * math.sin(p) + d  # negative slip, F = -slip_force
    if p <= psi1 + math.pi:
        return -w0
    return U * math.sin(p) - d


@pytest.mark.parametrize(
    "W,which,tol",
    [
        # single-harmonic truncation, measured against qf.simulate (event-located stick-slip
        # integration): 2.3-3.0 % on the stuck upper branch, <= 0.6 % on the lower branch,
        # 3.2-3.6 % in T_rel (5.9-6.3 % in T_abs) on the stick-slip upper branch
        (0.10, "upper", 0.04),
        (0.14, "upper", 0.04),
        (0.14, "lower", 0.01),
        (0.30, "lower", 0.01),
        (0.16, "upper", 0.05),
        (0.175, "upper", 0.05),
    ],
)
def test_first_harmonic_against_event_located_time_integration(paper_frfs, W, which, tol):
    """Cross-check of two of the package's methods (qf.simulate is validated against a separate
    integrator in test_differential): the single-harmonic truncation error."""
    r = paper_frfs[0.055]
    Z, w = r.Z, W * WN
    T = 2 * math.pi / w
    sols = sorted(_branch_solutions(r, w), key=lambda b: np.hypot(*b))
    xs, xc = sols[-1] if which == "upper" else sols[0]
    p, q = xs - Z, xc
    U, phi = math.hypot(p, q), math.atan2(q, p)
    # start on the harmonic-balance orbit (u, u', and the slip of the steady loop at t = 0)
    init = (U * math.sin(phi), U * w * math.cos(phi), _steady_loop_slip(ISO, U, phi))
    n_settle, n_rec = 80, 4
    tr = qf.simulate(
        ISO,
        qf.harmonic_base(Z, w),
        (n_settle + n_rec) * T,
        fs_out=256 / T,
        rtol=1e-10,
        atol=1e-13,
        initial=init,
    )
    m = tr.t >= n_settle * T * (1 - 1e-12)
    t, u = tr.t[m], tr.u[m]
    U1 = math.hypot(2 * np.mean(u * np.sin(w * t)), 2 * np.mean(u * np.cos(w * t)))
    assert abs(U1 / U - 1) < tol, (W, which, U1 / Z, U / Z)
    assert tr.slipping[m].any() == (U > ISO.slip_deflection)


@pytest.mark.parametrize("W", [0.13, 0.16])
def test_hill_unstable_middle_branch_leaves_in_the_time_domain(paper_frfs, W):
    # Independent check of Hill's verdict: started on the middle (unstable) solution, the
    # integrated motion leaves it for one of the two stable ones; started on those, it stays.
    r = paper_frfs[0.055]
    Z, w = r.Z, W * WN
    T = 2 * math.pi / w
    sols = sorted(_branch_solutions(r, w), key=lambda b: np.hypot(*b))
    assert len(sols) == 3
    amps = []
    for xs, xc in sols:
        p, q = xs - Z, xc
        U, phi = math.hypot(p, q), math.atan2(q, p)
        init = (U * math.sin(phi), U * w * math.cos(phi), _steady_loop_slip(ISO, U, phi))
        tr = qf.simulate(
            ISO,
            qf.harmonic_base(Z, w),
            150 * T,
            fs_out=128 / T,
            rtol=1e-10,
            atol=1e-13,
            initial=init,
        )
        m = tr.t >= 146 * T
        t, u = tr.t[m], tr.u[m]
        amps.append((U, math.hypot(2 * np.mean(u * np.sin(w * t)), 2 * np.mean(u * np.cos(w * t)))))
    (U_lo, U1_lo), (U_mid, U1_mid), (U_up, U1_up) = amps
    assert abs(U1_lo / U_lo - 1) < 0.05 and abs(U1_up / U_up - 1) < 0.05
    # the middle one ends near one of the stable amplitudes, far from its own
    assert min(abs(U1_mid - U1_lo), abs(U1_mid - U1_up)) < 0.05 * U_up
    assert abs(U1_mid / U_mid - 1) > 0.2


def test_a_stick_slip_stretch_that_only_just_opens_is_not_skipped():
    """Designs of a random scan of the design sensitivities where U exceeds d by only ~2e-7 m
    over a stretch about 1 rad/s wide (U nearly tangent to d). Newton on U = d from the
    interpolated guess of a long step could land on the far crossing (the slip end for an
    onset): the stretch collapsed to one point (onset = end = 63.0747 rad/s, stroke = d) while
    slip forces 3e-6 relative away gave the whole stretch; a sibling design stopped with
    step_underflow at the onset. The located kink must now be the first crossing (the branch
    half way to it still on the side it comes from), else the step is halved. Checked: the
    stretch is 1.04-1.07 rad/s wide at all three slip forces, its onset and end move smoothly
    with the slip force (by 7.6e-3 / 7.8e-3 and -8.0e-3 / -8.1e-3 rad/s per step: the second
    differences are 0.8 % of the change across the three, the curvature of a near-tangency;
    bound 5 %, where a collapsed stretch gives 70 times the change), and the sibling
    completes."""
    base = qf.Isolator(
        m=0.3881827371386268, kv=22851.294856813853, kh=49456.944811152585, a=0.13544864735480125,
        L0=0.1954854453737058, slip_force=3.8775246960302496, zeta=0.08809957173620903,
    )  # fmt: skip
    z, win = 0.0031389527977672815, (1.9982033202454337, 196.87990435193242)
    ext = []
    for s in (-3e-6, 0.0, 3e-6):
        r = qf.frf(base.replace(slip_force=base.slip_force * (1 + s)), z, win, warn=False)
        assert r.status == "complete" and len(r.slip_extents) == 1
        ext.append(r.slip_extents[0])
    ext = np.array(ext)
    assert np.all(ext[:, 1] - ext[:, 0] > 1.0)
    first, second = ext[2] - ext[0], ext[0] - 2 * ext[1] + ext[2]
    assert np.all(np.abs(second) < 0.05 * np.abs(first)), (first, second)
    sib = qf.Isolator(
        m=0.46514021242184217, kv=9710.191523660085, kh=11870.070869363943, a=0.13303073939503374,
        L0=0.24161072729608077, slip_force=5.6839743185766975, zeta=0.08952931372261878,
    )  # fmt: skip
    r = qf.frf(sib, 0.019848357249216828, (1.3902365869301305, 73.07831512312637), warn=False)
    assert r.status == "complete", r.message
