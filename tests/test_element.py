"""The QZS dry-friction element against independent computations.

References: 30-digit mpmath tanh-sinh quadrature of the loop's defining integrals
(tests/_reference.py, which does not import qzsfric) and a brute-force return-mapping
Jenkins element driven through two cycles.
"""

import math

import numpy as np
import pytest
import qzsfric as qf
from _reference import fourier as mp_fourier
from _reference import slip_deflection as mp_slip_deflection
from scipy.optimize import brentq

PAPER = qf.Isolator.paper()


def _random_geometries(n, seed):
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        kv = 10 ** rng.uniform(3, 5)
        kh = kv * rng.uniform(0.0, 2.0)
        a = 10 ** rng.uniform(-2, -0.7)
        # monotone spring: L0/a <= 1 + kv/kh
        delta = rng.uniform(0, 1 + kv / kh) if kh > 0 else rng.uniform(0, 3)
        scale = kv * a  # force scale
        sf = scale * 10 ** rng.uniform(-3, 1.5)
        out.append(qf.Isolator(kv=kv, kh=kh, a=a, L0=delta * a, slip_force=sf))
    return out


CASES = [
    PAPER,
    PAPER.replace(slip_force=50.0),
    PAPER.replace(slip_force=0.05),
    PAPER.replace(slip_force=2000.0),
    PAPER.without_friction(),
    PAPER.linear().replace(slip_force=10.0),
] + _random_geometries(4, seed=1)


def _tol_fc(iso, ref_fc):
    # f_c = (4 muN/pi)(1 - d/U): an error delta in d (at most 4 eps relative, see
    # test_slip_deflection_against_mpmath: Newton on g, which is itself accurate to a few ulp)
    # propagates as (4 muN/pi) delta/U, an absolute floor independent of the method.
    floor = 4 * iso.slip_force / math.pi * 4 * 2.3e-16 if iso.has_friction else 0.0
    return 1e-13 * abs(ref_fc) + floor


@pytest.mark.parametrize(
    "iso",
    CASES,
    ids=lambda i: f"kv{i.kv:.3g}_kh{i.kh:.3g}_a{i.a:.3g}_L0{i.L0:.3g}_sf{i.slip_force:.3g}",
)
def test_fourier_coefficients_match_30_digit_quadrature(iso):
    """Default method to 1e-13 relative over U in [1e-6 a, 100 a], incl. U = d (1 +- 1e-9)
    and d (1 +- 1e-6) around the slip onset."""
    U = list(np.geomspace(1e-6 * iso.a, 100 * iso.a, 17))
    if iso.has_friction:
        d = iso.slip_deflection
        U += [d * (1 - 1e-6), d * (1 - 1e-9), d * (1 + 1e-9), d * (1 + 1e-6), d * (1 + 1e-3)]
        U += [1.5 * d, 3 * d]
    U = np.array(U)
    fs, fc = qf.fourier_coefficients(iso, U)
    fsq, fcq = qf.fourier_coefficients(iso, U, method="quadrature")
    for i, u in enumerate(U):
        rfs, rfc, _, _ = mp_fourier(u, iso.kv, iso.kh, iso.a, iso.L0, iso.slip_force)
        rfs, rfc = float(rfs), float(rfc)
        assert abs(fs[i] - rfs) <= 1e-13 * abs(rfs), (u, fs[i], rfs)
        assert abs(fsq[i] - rfs) <= 1e-13 * abs(rfs), (u, fsq[i], rfs)
        assert abs(fc[i] - rfc) <= _tol_fc(iso, rfc), (u, fc[i], rfc)
        assert abs(fcq[i] - rfc) <= _tol_fc(iso, rfc)


def test_slip_deflection_against_mpmath():
    for iso in CASES + _random_geometries(30, seed=11):
        if iso.has_friction:
            ref = float(mp_slip_deflection(iso.kv, iso.kh, iso.a, iso.L0, iso.slip_force))
            # measured <= 0.99 ulp over these 40 geometries; asserted 4 ulp
            assert abs(iso.slip_deflection - ref) <= 4 * 2.3e-16 * ref


@pytest.mark.parametrize(
    "iso", [PAPER, PAPER.replace(slip_force=300.0), _random_geometries(1, 7)[0]]
)
def test_derivatives_against_30_digit_central_differences(iso):
    d = iso.slip_deflection
    U = np.array([1e-4 * iso.a, 0.5 * d, 0.99 * d, 1.01 * d, 2 * d, 10 * d, 50 * iso.a])
    _, _, dfs, dfc = qf.fourier_coefficients(iso, U, derivatives=True)
    for i, u in enumerate(U):
        _, _, rdfs, rdfc = mp_fourier(u, iso.kv, iso.kh, iso.a, iso.L0, iso.slip_force)
        # mpmath central difference with h = 1e-12 U at 45 digits: truncation ~1e-24 relative.
        # measured <= 4.3e-15 (df_s) and 2.1e-16 (df_c) relative over these 21 points;
        # asserted 5e-14
        scale = max(abs(float(rdfs)), 1e-6 * iso.kv)
        assert abs(dfs[i] - float(rdfs)) <= 5e-14 * scale, (u, dfs[i], float(rdfs))
        assert abs(dfc[i] - float(rdfc)) <= 5e-14 * max(abs(float(rdfc)), 1e-9), (
            u,
            dfc[i],
            float(rdfc),
        )


def test_derivatives_against_double_precision_finite_differences_on_a_grid():
    # Independent of mpmath: central differences of the function itself, h = 1e-5 U, error
    # O(h^2 f''') + eps/h ~ 1e-9 relative; skip points within 1e-4 of the kink at U = d.
    iso = PAPER.replace(slip_force=25.0)
    d = iso.slip_deflection
    U = np.geomspace(1e-3 * iso.a, 20 * iso.a, 300)
    U = U[np.abs(U / d - 1) > 1e-4]
    h = 1e-5 * U
    fs, fc, dfs, dfc = qf.fourier_coefficients(iso, U, derivatives=True)
    fsp, fcp = qf.fourier_coefficients(iso, U + h)
    fsm, fcm = qf.fourier_coefficients(iso, U - h)
    np.testing.assert_allclose(dfs, (fsp - fsm) / (2 * h), rtol=2e-7, atol=1e-7 * iso.kv)
    np.testing.assert_allclose(dfc, (fcp - fcm) / (2 * h), rtol=2e-7, atol=1e-7 * iso.kv)


def test_limits_U_to_zero():
    # Exact QZS: f_s = (3/8)(kh L0/a) (U/a)^2 U (1 - (5/12)... ) -> leading term (3/8) kg q^2 U.
    U = 1e-6 * PAPER.a
    fs, fc, dfs, dfc = qf.fourier_coefficients(PAPER, U, derivatives=True)
    kg = PAPER.kh * PAPER.L0 / PAPER.a
    q2 = (U / PAPER.a) ** 2
    # next term of the series: -2 c2 c3 q^4 = -(15/64)... relative O(q^2) = 1e-12.
    assert fs == pytest.approx(0.375 * kg * q2 * U, rel=1e-11)
    assert dfs == pytest.approx(3 * 0.375 * kg * q2, rel=1e-11)
    assert fc == 0.0 and dfc == 0.0
    fs0, fc0, dfs0, _ = qf.fourier_coefficients(PAPER, 0.0, derivatives=True)
    assert (fs0, fc0, dfs0) == (0.0, 0.0, 0.0)
    # Non-QZS geometry: f_s / U -> k0.
    iso = PAPER.replace(L0=0.12)
    fs, _ = qf.fourier_coefficients(iso, 1e-7)
    assert fs / 1e-7 == pytest.approx(iso.k0, rel=1e-9)


@pytest.mark.parametrize("sf", [0.05, 10.0, 2000.0])
def test_limits_U_to_d_from_both_sides(sf):
    iso = PAPER.replace(slip_force=sf)
    d = iso.slip_deflection
    below = qf.fourier_coefficients(iso, d * (1 - 1e-12), derivatives=True)
    above = qf.fourier_coefficients(iso, d * (1 + 1e-12), derivatives=True)
    # f_s, f_c and df_s/dU are continuous at d (the end-point terms of df_s/dU cancel);
    # a change of U by 2e-12 d moves f_s by dfs * 2e-12 d.
    assert above[0] == pytest.approx(below[0], rel=1e-10)
    assert abs(above[1]) < 1e-10 * sf and below[1] == 0.0
    # df_s/dU approaches its limit like sqrt(w0/U): the slip plateau [psi1, 3pi/2] has width
    # 2 asin(sqrt(w0/U)) and there the stick integrand k(s)(sin psi - 1) sin psi ~ 2 k(d), so
    # |above - below| <= (8/pi) k(d) sqrt(w0/U) (times 1.5 for the neglected terms) ...
    kd = iso.stiffness(d)
    assert abs(above[2] - below[2]) <= 1.5 * 8 / math.pi * kd * math.sqrt(1e-12)
    # ... and the gap scales as sqrt(w0): 1e4 times more w0 -> about 100 times the gap.
    far = qf.fourier_coefficients(iso, d * (1 + 1e-8), derivatives=True)
    ratio = abs(far[2] - below[2]) / abs(above[2] - below[2])
    assert 50 < ratio < 200, ratio
    # df_c/dU jumps from 0 to 4 muN/(pi d) (ERRATA item 16).
    assert below[3] == 0.0
    assert above[3] == pytest.approx(4 * sf / (math.pi * d), rel=1e-9)


def test_slip_force_limits_are_finite():
    U = np.geomspace(1e-6, 10.0, 50)
    for sf in [1e-12, 1e-3, 1e8, 1e12, math.inf]:
        iso = PAPER.replace(slip_force=sf)
        res = qf.fourier_coefficients(iso, U, derivatives=True)
        assert all(np.all(np.isfinite(r)) for r in res), sf
    # slip force -> 0: pure Coulomb, f_c -> 4 muN/pi, f_s -> 0
    iso = PAPER.replace(slip_force=1e-9)
    fs, fc = qf.fourier_coefficients(iso, 0.01)
    assert fc == pytest.approx(4e-9 / math.pi, rel=1e-6) and abs(fs) < 1e-9
    # slip force -> inf: equal to the frictionless element wherever U < d
    big = PAPER.replace(slip_force=1e7)
    a = qf.fourier_coefficients(big, U)
    b = qf.fourier_coefficients(PAPER.without_friction(), U)
    np.testing.assert_array_equal(a[0], b[0])


def _return_mapping_loop(iso, U, n_per_cycle):
    """Brute-force Jenkins element: trial spring deflection, project onto |g| <= muN."""
    sf = iso.slip_force
    d = brentq(
        lambda s: iso.spring_force(s) - sf, 0.0, 100 * iso.a + sf / iso.kv, xtol=1e-18, rtol=8.9e-16
    )
    w = 0.0
    psi = np.linspace(0, 4 * math.pi, 2 * n_per_cycle + 1)
    F = np.empty_like(psi)
    for i, p in enumerate(psi):
        u = U * math.sin(p)
        s = u - w
        f = float(iso.spring_force(s))
        if f > sf:
            s, f = d, sf
            w = u - d
        elif f < -sf:
            s, f = -d, -sf
            w = u + d
        F[i] = f
    return psi, F


@pytest.mark.parametrize("ratio", [0.7, 1.2, 3.0, 20.0])
def test_loop_against_return_mapping_jenkins_element(ratio):
    iso = PAPER
    U = ratio * iso.slip_deflection
    n = 4000
    psi, F = _return_mapping_loop(iso, U, n)
    # Second cycle is the steady loop (first cycle starts from the virgin state w = 0).
    u_loop, F_loop = qf.hysteresis_loop(iso, U, n + 1)
    np.testing.assert_allclose(u_loop, U * np.sin(psi[n:] - 2 * math.pi), atol=1e-15 * U)
    # Exact at the samples (rate independent): only rounding of d and sin differ (measured
    # <= 2.6e-14 of the slip force over the four amplitudes; asserted 1e-13).
    np.testing.assert_allclose(F_loop, F[n:], atol=1e-13 * iso.slip_force)
    assert np.max(np.abs(F_loop)) <= iso.slip_force * (1 + 1e-15)


@pytest.mark.parametrize("ratio", [0.5, 1.05, 2.0, 10.0])
def test_loop_area_is_pi_U_fc(ratio):
    iso = PAPER.replace(slip_force=20.0)
    U = ratio * iso.slip_deflection
    u, F = qf.hysteresis_loop(iso, U, 400_001)
    dissipated = np.trapezoid(F, u)  # closed-loop integral of F du over one cycle
    _, fc = qf.fourier_coefficients(iso, U)
    # = pi U f_c >= 0 (since du = U cos(psi) dpsi). Trapezoid error O(h^2) with kinks at the
    # slip transitions: measured <= 9.9e-11 relative at 4e5 points (asserted 5e-10); plus
    # rounding ~1e-12 U muN when stuck.
    assert fc >= 0 and dissipated > -1e-12 * U * iso.slip_force
    assert (
        abs(dissipated - math.pi * U * fc) <= 5e-10 * math.pi * U * fc + 1e-12 * U * iso.slip_force
    )


def test_transition_angle_and_offset():
    iso = PAPER
    d = iso.slip_deflection
    U = np.array([0.5 * d, d, 1.0001 * d, 2 * d, 100 * d])
    w0 = qf.slip_offset(iso, U)
    np.testing.assert_array_equal(w0, np.where(U > d, U - d, 0.0))
    psi1 = qf.transition_angle(iso, U)
    assert np.isnan(psi1[0]) and np.isnan(psi1[1])
    # sin(psi1) = 1 - 2 d/U and psi1 in (pi/2, 3 pi/2) (ERRATA item 5)
    np.testing.assert_allclose(np.sin(psi1[2:]), 1 - 2 * d / U[2:], atol=1e-15)
    assert np.all((psi1[2:] > math.pi / 2) & (psi1[2:] < 1.5 * math.pi))
    # at psi1 the stick branch reaches -muN
    for u, p in zip(U[2:], psi1[2:], strict=True):
        assert iso.spring_force(u * math.sin(p) - (u - d)) == pytest.approx(
            -iso.slip_force, rel=1e-9
        )


def test_methods_agree_and_closed_form_is_worse():
    iso = PAPER.replace(slip_force=0.05)
    U = np.geomspace(1.01 * iso.slip_deflection, 50 * iso.a, 30)
    fa, _ = qf.fourier_coefficients(iso, U)
    fcl, _ = qf.fourier_coefficients(iso, U, method="closed")
    rel = np.abs(fcl / fa - 1)
    # The Appendix closed form cancels for small slip forces (documented); quadrature does not.
    assert rel.max() > 1e-12 and rel.max() < 1e-5


def test_bad_inputs():
    with pytest.raises(ValueError, match=r"U = -1.0 is invalid"):
        qf.fourier_coefficients(PAPER, -1.0)
    with pytest.raises(ValueError, match="U = nan"):
        qf.fourier_coefficients(PAPER, [0.1, float("nan")])
    with pytest.raises(ValueError, match="method"):
        qf.fourier_coefficients(PAPER, 0.1, method="elliptic")
    with pytest.raises(TypeError):
        qf.fourier_coefficients("paper", 0.1)
    with pytest.raises(ValueError, match="bistable"):
        qf.fourier_coefficients(qf.Isolator(L0=0.2), 0.01)
    # bistable without friction: fully stuck coefficients are fine
    fs, fc = qf.fourier_coefficients(qf.Isolator(L0=0.2, slip_force=math.inf), 0.01)
    assert fs < 0 and fc == 0.0
    with pytest.raises(ValueError, match="n = 1"):
        qf.hysteresis_loop(PAPER, 0.01, n=1)
