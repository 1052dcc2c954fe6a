"""Property-based checks of the element (hypothesis): invariants that must hold for any valid
monotone geometry, slip force and amplitude."""

import math

import numpy as np
import qzsfric as qf
from hypothesis import given, settings
from hypothesis import strategies as st


@st.composite
def isolators(draw):
    kv = draw(st.floats(1e2, 1e6))
    kh = draw(st.one_of(st.just(0.0), st.floats(1e-3, 3.0))) * kv
    a = draw(st.floats(1e-3, 1.0))
    # monotone spring: L0/a <= 1 + kv/kh
    delta = (
        draw(st.floats(0.0, 1.0)) * min(1 + kv / kh, 50.0) if kh > 0 else draw(st.floats(0.0, 5.0))
    )
    sf = draw(st.one_of(st.just(math.inf), st.floats(1e-4, 1e2).map(lambda r: r * kv * a)))
    return qf.Isolator(kv=kv, kh=kh, a=a, L0=delta * a, slip_force=sf)


amplitude_ratio = st.floats(1e-6, 100.0)


@settings(max_examples=300, deadline=None)
@given(iso=isolators(), q=amplitude_ratio)
def test_force_bounded_and_dissipation_nonnegative(iso, q):
    U = q * iso.a
    u, F = qf.hysteresis_loop(iso, U, 361)
    if iso.has_friction:
        assert np.all(np.abs(F) <= iso.slip_force * (1 + 1e-12))
    fs, fc = qf.fourier_coefficients(iso, U)
    assert fc >= 0.0 and math.isfinite(fs)
    if iso.has_friction and U > iso.slip_deflection:
        assert fc > 0.0
        # |first harmonic| of a force bounded by muN cannot exceed (4/pi) muN
        assert math.hypot(fs, fc) <= 4 / math.pi * iso.slip_force * (1 + 1e-12)


@settings(max_examples=200, deadline=None)
@given(iso=isolators(), q=amplitude_ratio, lam=st.floats(1e-3, 1e3), mu=st.floats(1e-3, 1e3))
def test_scaling_invariance(iso, q, lam, mu):
    # lengths x lam, forces x mu: stiffnesses x mu/lam; then f(lam U) = mu f(U) and
    # f'(lam U) = mu/lam f'(U)
    scaled = iso.replace(
        kv=iso.kv * mu / lam,
        kh=iso.kh * mu / lam,
        a=iso.a * lam,
        L0=iso.L0 * lam,
        slip_force=iso.slip_force * mu,
    )
    U = q * iso.a
    a = qf.fourier_coefficients(iso, U, derivatives=True)
    b = qf.fourier_coefficients(scaled, lam * U, derivatives=True)
    if iso.has_friction and abs(U / iso.slip_deflection - 1) < 1e-9:
        return  # the stuck/slip decision itself is rounding-sensitive within 1e-9 of U = d
    tol = 1e-11
    assert abs(b[0] - mu * a[0]) <= tol * abs(mu * a[0]) + 1e-13 * mu * iso.kv * U
    fc_floor = 1e-13 * mu * iso.slip_force if iso.has_friction else 0.0
    assert abs(b[1] - mu * a[1]) <= tol * abs(mu * a[1]) + fc_floor
    assert abs(b[2] - mu / lam * a[2]) <= tol * abs(mu / lam * a[2]) + 1e-12 * mu / lam * iso.kv


@settings(max_examples=200, deadline=None)
@given(iso=isolators(), q=amplitude_ratio)
def test_loop_is_odd_symmetric(iso, q):
    U = q * iso.a
    u, F = qf.hysteresis_loop(iso, U, 721)  # psi = k pi / 360; F(psi + pi) = -F(psi)
    np.testing.assert_allclose(F[360:], -F[:361], atol=1e-12 * max(np.abs(F).max(), 1e-300))
