"""Property tests across the harmonic-balance and time-domain API (hypothesis): scaling
invariance and independence of the thread count."""

import numpy as np
import qzsfric as qf
from hypothesis import given, settings
from hypothesis import strategies as st

PAPER = qf.Isolator.paper()


def _scaled(iso, lam, mu):
    # lengths x lam, forces x mu, time unchanged: stiffness and mass x mu/lam (omega_n, zeta kept)
    return iso.replace(
        m=iso.m * mu / lam,
        kv=iso.kv * mu / lam,
        kh=iso.kh * mu / lam,
        a=iso.a * lam,
        L0=iso.L0 * lam,
        slip_force=iso.slip_force * mu,
    )


@settings(max_examples=12, deadline=None)
@given(lam=st.floats(1e-2, 1e2), mu=st.floats(1e-2, 1e2), zhat=st.floats(0.02, 0.06))
def test_frf_is_invariant_under_consistent_scaling(lam, mu, zhat):
    iso2 = _scaled(PAPER, lam, mu)
    wn = PAPER.omega_n
    a = qf.frf(PAPER, zhat * PAPER.a, (0.05 * wn, 0.3 * wn), warn=False)
    b = qf.frf(iso2, zhat * iso2.a, (0.05 * wn, 0.3 * wn), warn=False)
    # same branch in nondimensional terms: folds and the transmissibility at the folds agree to
    # the 1e-8 location tolerance of the special points
    assert len(a.folds) == len(b.folds)
    np.testing.assert_allclose(b.folds, a.folds, rtol=1e-7)
    assert [s.kind for s in a.special] == [s.kind for s in b.special]
    np.testing.assert_allclose(
        [s.T_abs for s in b.special], [s.T_abs for s in a.special], rtol=1e-6
    )


@settings(max_examples=8, deadline=None)
@given(lam=st.floats(1e-2, 1e2), mu=st.floats(1e-2, 1e2))
def test_simulation_scales_lengths_and_forces(lam, mu):
    iso2 = _scaled(PAPER, lam, mu)
    exc1 = qf.harmonic_base(0.05 * PAPER.a, 0.16 * PAPER.omega_n)
    exc2 = qf.harmonic_base(0.05 * iso2.a, 0.16 * PAPER.omega_n)
    t1 = qf.simulate(PAPER, exc1, t_end=1.0, fs_out=2000.0, rtol=1e-10, atol=1e-14)
    t2 = qf.simulate(iso2, exc2, t_end=1.0, fs_out=2000.0, rtol=1e-10, atol=1e-14 * lam)
    # event times shift by the integration tolerance only: compare to 1e-6 of the scale
    np.testing.assert_allclose(t2.u / lam, t1.u, atol=1e-6 * np.abs(t1.u).max())
    np.testing.assert_allclose(t2.force / mu, t1.force, atol=1e-5 * PAPER.slip_force)


def test_monte_carlo_does_not_depend_on_threads():
    a = qf.monte_carlo(PAPER, 3, qf.g2_per_hz(0.1), duration=2.0, threads=1, progress=False)
    b = qf.monte_carlo(PAPER, 3, qf.g2_per_hz(0.1), duration=2.0, threads=2, progress=False)
    np.testing.assert_array_equal(a.psd_runs, b.psd_runs)
