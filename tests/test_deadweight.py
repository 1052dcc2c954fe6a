"""The static load through the friction contact (deadweight) and the payload mismatch.

Independent references: the textbook spring force (kv + kh (1 - L0/sqrt(s^2 + a^2))) s solved
with scipy's brentq, its analytic derivative, and the model's sign convention
(static_load - slip_force <= g(s) <= static_load + slip_force while stuck).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import qzsfric as qf
from scipy.optimize import brentq


def g_textbook(iso: qf.Isolator, s: float) -> float:
    return (iso.kv + iso.kh * (1.0 - iso.L0 / math.sqrt(s * s + iso.a * iso.a))) * s


def k_textbook(iso: qf.Isolator, s: float) -> float:
    return iso.kv + iso.kh * (1.0 - iso.L0 * iso.a**2 / (s * s + iso.a**2) ** 1.5)


def g_inverse(iso: qf.Isolator, f: float) -> float:
    return brentq(lambda s: g_textbook(iso, s) - f, -10 * iso.a, 10 * iso.a, xtol=1e-16, rtol=1e-15)


def test_defaults_are_the_paper_model():
    iso = qf.Isolator.paper()
    assert iso.static_load == 0.0 and iso.payload_mismatch == 0.0
    d = iso.slip_deflection
    # Without static load the thresholds are exactly (-d, d): the same Newton root.
    assert iso.slip_thresholds == (-d, d)
    assert iso.rest_point == 0.0
    assert iso.rest_stiffness == 0.0  # exact QZS: k0 = 0
    assert iso.slip_margin == iso.slip_force
    assert iso.without_friction().slip_thresholds == (-math.inf, math.inf)


@pytest.mark.parametrize("L", [9.81, 0.5, 15.0, 25.0])
def test_slip_thresholds_solve_g_equals_static_load_minus_plus_slip_force(L):
    iso = qf.Isolator.paper().replace(static_load=L)
    s_dn, s_up = iso.slip_thresholds
    # brentq on the textbook g to 4 ulp; g is evaluated in a cancellation-free form in the
    # core, the textbook form loses up to ~1e-13 relative at these stretches: 1e-12 covers it.
    assert s_dn == pytest.approx(g_inverse(iso, L - iso.slip_force), rel=1e-12, abs=1e-16)
    assert s_up == pytest.approx(g_inverse(iso, L + iso.slip_force), rel=1e-12)
    assert s_dn < s_up
    # L < slip_force: s_dn < 0 is the nearer threshold; L > slip_force: both positive.
    assert (s_dn < 0) == (L < iso.slip_force)
    assert iso.slip_margin == pytest.approx(iso.slip_force - L, rel=0, abs=1e-15 * L)


def test_with_deadweight_is_m_g():
    iso = qf.Isolator.paper().replace(m=2.5)
    assert iso.with_deadweight().static_load == 2.5 * 9.81
    assert iso.with_deadweight(g=1.62).static_load == 2.5 * 1.62
    assert qf.Isolator.paper().with_deadweight().slip_margin == pytest.approx(0.19, abs=1e-13)
    with pytest.raises(ValueError, match=r"^g = -1.0 is invalid: allowed range is 0 <= g"):
        iso.with_deadweight(g=-1.0)


@pytest.mark.parametrize("dW", [0.5, -0.5, 3.0, -40.0])
def test_rest_point_and_its_stiffness(dW):
    iso = qf.Isolator.paper().with_deadweight().replace(payload_mismatch=dW)
    s = iso.rest_point
    assert s == pytest.approx(g_inverse(iso, -dW), rel=1e-12)
    assert np.sign(s) == -np.sign(dW)  # a heavier payload sits lower
    # Analytic derivative of the textbook g (no cancellation at these stretches: 1e-12).
    assert iso.rest_stiffness == pytest.approx(k_textbook(iso, s), rel=1e-12)
    assert iso.rest_omega_n == pytest.approx(math.sqrt(k_textbook(iso, s) / iso.m), rel=1e-12)
    assert iso.rest_stiffness > 0  # away from the QZS point the spring is stiff again


@pytest.mark.parametrize(
    "name, value, allowed",
    [
        ("static_load", -1.0, "0 <= static_load < inf [N]"),
        ("static_load", math.inf, "0 <= static_load < inf [N]"),
        ("static_load", math.nan, "0 <= static_load < inf [N]"),
        ("payload_mismatch", math.nan, "-inf < payload_mismatch < inf [N]"),
        ("payload_mismatch", -math.inf, "-inf < payload_mismatch < inf [N]"),
    ],
)
def test_bad_loads_are_one_line_value_errors(name, value, allowed):
    with pytest.raises(ValueError) as e:
        qf.Isolator.paper().replace(**{name: value})
    msg = str(e.value)
    assert "\n" not in msg
    assert msg == f"{name} = {value!r} is invalid: allowed range is {allowed}"


def test_bistable_rest_point_with_mismatch_is_refused():
    iso = qf.Isolator.paper().replace(L0=0.3, slip_force=math.inf, payload_mismatch=1.0)
    with pytest.raises(ValueError, match="rest point"):
        _ = iso.rest_point
    # the design payload keeps the geometric centre as its rest point
    assert iso.replace(payload_mismatch=0.0).rest_point == 0.0


# -- the element with asymmetric thresholds ------------------------------------------------------


def return_mapping_forces(iso, u0, U, psi, cycles=3):
    """Brute-force Jenkins element: u = u0 + U sin(psi) sampled on `psi` (one period, extrema
    included), repeated `cycles` times from w = 0; each sample projects the trial stretch onto
    the stick interval [s_dn, s_up] (exact for a rate-independent element when u is monotone
    between samples). Thresholds from brentq on the textbook g. Returns the last cycle's F."""
    lo, hi = iso.static_load - iso.slip_force, iso.static_load + iso.slip_force
    s_dn, s_up = g_inverse(iso, lo), g_inverse(iso, hi)
    w = 0.0
    F = np.empty_like(psi)
    for _ in range(cycles):
        for i, p in enumerate(psi):
            s = u0 + U * math.sin(p) - w
            if s > s_up:
                w += s - s_up
                s = s_up
            elif s < s_dn:
                w += s - s_dn
                s = s_dn
            F[i] = g_textbook(iso, s)
    return F


LOOP_CASES = [
    # (static_load, u0, U): stuck, shaken down below, shaken down above, slipping both ways
    (9.81, 0.0, 0.003),
    (9.81, 0.0, 0.006),
    (5.0, 0.01, 0.006),
    (9.81, 0.0, 0.02),
    (5.0, 0.0, 0.2),
]


@pytest.mark.parametrize("L, u0, U", LOOP_CASES)
def test_loop_matches_brute_force_return_mapping(L, u0, U):
    iso = qf.Isolator.paper().replace(static_load=L)
    n = 4001
    u, F = qf.hysteresis_loop(iso, U, n=n, u0=u0)
    psi = np.linspace(0.0, 2.0 * math.pi, n)
    Fb = return_mapping_forces(iso, u0, U, psi)
    # Both exact at the samples: only rounding (textbook g ~1e-13 relative, brentq 1e-15 in s
    # times k <= 1e5 N/m): measured <= 3e-12 N; 1e-10 N (1e-11 of the slip force) bound.
    assert np.max(np.abs(F - Fb)) < 1e-10
    np.testing.assert_allclose(u, u0 + U * np.sin(psi), rtol=0, atol=1e-15)


def loop_by_arcs(iso, u0, U):
    """The steady loop of the derivation (independent of the core): returns F(psi) and the
    break points, with thresholds from brentq on the textbook g."""
    lo, hi = iso.static_load - iso.slip_force, iso.static_load + iso.slip_force
    s_dn, s_up = g_inverse(iso, lo), g_inverse(iso, hi)
    D = s_up - s_dn
    if 2 * U > D:
        t1 = 2 * math.asin(math.sqrt(D / (2 * U)))

        def F(p):
            p = (p - math.pi / 2) % (2 * math.pi) + math.pi / 2
            if p <= math.pi / 2 + t1:
                return g_textbook(iso, u0 + U * math.sin(p) - (u0 + U - s_up))
            if p <= 1.5 * math.pi:
                return lo
            if p <= 1.5 * math.pi + t1:
                return g_textbook(iso, u0 + U * math.sin(p) - (u0 - U - s_dn))
            return hi

        return F, [math.pi / 2, math.pi / 2 + t1, 1.5 * math.pi, 1.5 * math.pi + t1]
    s0 = s_up - U if u0 + U > s_up else (s_dn + U if u0 - U < s_dn else u0)
    return (lambda p: g_textbook(iso, s0 + U * math.sin(p))), [math.pi / 2, 1.5 * math.pi]


@pytest.mark.parametrize("L, u0, U", LOOP_CASES)
def test_harmonics_against_scipy_quadrature(L, u0, U):
    from scipy.integrate import quad

    iso = qf.Isolator.paper().replace(static_load=L)
    H = 4
    A0, a, b = qf.element_harmonics(iso, U, H, u0=u0)
    F, pts = loop_by_arcs(iso, u0, U)

    def integral(fn):
        # one period starting at the top of u, so that every break point lies inside
        lo, hi = math.pi / 2, 2.5 * math.pi
        return quad(fn, lo, hi, points=pts[1:], epsabs=1e-12, epsrel=1e-12, limit=400)[0]

    # quad on the smooth pieces to 1e-12 (it reports roundoff below); the core ~1e-14:
    # 1e-11 N bound (1e-12 of the slip force).
    assert A0 == pytest.approx(integral(F) / (2 * math.pi), abs=1e-11)
    for k in range(1, H + 1):
        ak = integral(lambda p, k=k: F(p) * math.cos(k * p)) / math.pi
        bk = integral(lambda p, k=k: F(p) * math.sin(k * p)) / math.pi
        assert a[k - 1] == pytest.approx(ak, abs=1e-11), k
        assert b[k - 1] == pytest.approx(bk, abs=1e-11), k
    if 2 * U > np.subtract(*iso.slip_thresholds[::-1]) and L > 0:
        # the asymmetric slipping loop has a mean and even orders
        assert abs(A0) > 1e-3 and abs(a[1]) + abs(b[1]) > 1e-3


def test_first_harmonic_and_derivatives_with_static_load():
    iso = qf.Isolator.paper().with_deadweight()
    U = np.array([0.004, 0.02, 0.1])
    fs, fc, dfs, dfc = qf.fourier_coefficients(iso, U, derivatives=True)
    _, a, b = qf.element_harmonics(iso, U, 1)
    np.testing.assert_array_equal(fs, b[:, 0])
    np.testing.assert_array_equal(fc, a[:, 0])
    # derivatives against central differences of the coefficients (step 1e-7 m; truncation
    # ~ h^2 f''' ~ 1e-14 * 1e9, rounding 1e-15 N / 1e-7 m ~ 1e-8): 1e-5 relative bound.
    h = 1e-7
    fp, cp = qf.fourier_coefficients(iso, U + h)
    fm, cm = qf.fourier_coefficients(iso, U - h)
    np.testing.assert_allclose(dfs, (fp - fm) / (2 * h), rtol=1e-5, atol=1e-4)
    np.testing.assert_allclose(dfc, (cp - cm) / (2 * h), rtol=1e-5, atol=1e-4)


def test_symmetric_element_is_unchanged_by_the_new_path():
    iso = qf.Isolator.paper()
    U = np.array([0.005, 0.02, 0.3])
    A0, a, b = qf.element_harmonics(iso, U, 3)
    fs, fc = qf.fourier_coefficients(iso, U)
    # GL on the arcs vs the symmetric element's own evaluation: 1e-12 of the slip force
    np.testing.assert_allclose(b[:, 0], fs, rtol=0, atol=1e-11)
    np.testing.assert_allclose(a[:, 0], fc, rtol=0, atol=1e-11)
    np.testing.assert_allclose(A0, 0.0, atol=1e-12)
    np.testing.assert_allclose(a[:, 1], 0.0, atol=1e-12)


def test_element_refuses_a_load_the_contact_cannot_hold():
    iso = qf.Isolator.paper().replace(static_load=10.0)
    with pytest.raises(ValueError, match=r"^static_load = 10.0 is invalid: allowed range is 0 <="):
        qf.fourier_coefficients(iso, 0.01)
    with pytest.raises(ValueError, match=r"^static_load = 10.0 is invalid"):
        qf.hysteresis_loop(iso, 0.01)


# -- time domain ---------------------------------------------------------------------------------

RATCHET_CASES = [
    # (static_load, payload_mismatch, Z, omega): the paper's isolator with its own weight
    (9.81, 0.0, 0.0044, 20.0),
    (9.81, 0.0, 0.002, 35.0),
    (9.81, -0.3, 0.0044, 20.0),
    (5.0, -1.0, 0.0044, 20.0),
]


@pytest.mark.parametrize("L, dW, Z, om", RATCHET_CASES)
def test_ratchet_against_independent_event_integrator(L, dW, Z, om):
    import _deadweight_int as ref

    iso = qf.Isolator.paper().replace(static_load=L, payload_mismatch=dW)
    T = 2 * math.pi / om
    te = 10 * T
    tr = qf.simulate(iso, qf.harmonic_base(Z, om), te, fs_out=64 / T, rtol=1e-10, atol=1e-14)
    r, n_events = ref.simulate(iso, lambda t: -Z * om * om * math.sin(om * t), te, tr.t)
    # Measured: |du|, |dw| <= 6e-12 m (5.4e-11 m for L = 5, dW = -1 N) over 10 cycles at
    # rtol 1e-10 against scipy DOP853 at 1e-12; bound 5e-10 m (1e-8 of the drift scale).
    np.testing.assert_allclose(tr.u, r["u"], rtol=0, atol=5e-10)
    np.testing.assert_allclose(tr.w, r["w"], rtol=0, atol=5e-10)
    assert tr.stats["events"] == n_events
    # it ratchets down: the slider's net slip is negative and grows cycle by cycle
    assert tr.w[-1] < -1e-3
    # the spring force stays within the asymmetric thresholds
    assert tr.force.min() >= L - iso.slip_force - 1e-9
    assert tr.force.max() <= L + iso.slip_force + 1e-9


@pytest.mark.parametrize("L, dW, Z, om", RATCHET_CASES)
def test_energy_balance_with_the_sinking_payload(L, dW, Z, om):
    # work_in = viscous + friction + change of stored energy + static_work, static_work =
    # L (w_end - w_start) + dW (u_end - u_start) = minus the potential energy the payload lost
    # (derivation: multiply m u'' + c u' + g(s) + dW = -m z'' by u', with g(s) u' = dG/dt +
    # g w' and g w' = L w' + muN |w'| in slip).
    iso = qf.Isolator.paper().replace(static_load=L, payload_mismatch=dW)
    T = 2 * math.pi / om
    exc = qf.harmonic_base(Z, om)
    s = qf.simulate(iso, exc, 10 * T, fs_out=64 / T, summary=True, rtol=1e-10, atol=1e-14)
    tr = qf.simulate(iso, exc, 10 * T, fs_out=64 / T, rtol=1e-10, atol=1e-14)
    assert s.static_work == pytest.approx(
        L * (tr.w[-1] - tr.w[0]) + dW * (tr.u[-1] - tr.u[0]), rel=1e-9, abs=1e-14
    )
    # friction dissipation is muN times the total slip travel (>= |net slip|)
    assert s.dissipated_friction >= iso.slip_force * abs(tr.w[-1]) * (1 - 1e-9)
    # Measured residual <= 1.8e-10 J against work terms of 0.03-1.4 J: bound 1e-8 J.
    assert abs(s.energy_residual) < 1e-8
    scale = s.work_in + abs(s.static_work)
    assert abs(s.energy_residual) < 1e-8 * scale
    assert s.drift == pytest.approx(tr.w[-1] - tr.w[0], rel=0, abs=1e-15)
    np.testing.assert_allclose(s.mean_x, np.mean(tr.x), rtol=1e-12, atol=1e-15)


def test_stepped_sine_drift_per_cycle_matches_the_long_integration():
    iso = qf.Isolator.paper().with_deadweight()
    Z, om = 0.0044, 20.0
    T = 2 * math.pi / om
    settle, record = 6, 4
    sw = qf.stepped_sine(iso, Z, [om], settle_cycles=settle, record_cycles=record)
    tr = qf.simulate(iso, qf.harmonic_base(Z, om), (settle + record) * T, fs_out=64 / T)
    i0 = settle * 64
    direct = (tr.w[-1] - tr.w[i0]) / record
    # Same start and protocol, integrated separately at rtol 1e-8: measured agreement to
    # ~1e-10 relative; bound 1e-7 relative.
    assert sw.drift_per_cycle[0] == pytest.approx(direct, rel=1e-7)
    assert sw.drift_per_cycle[0] < 0
    # at L = 0 the symmetric steady loop has no net slip per cycle
    sym = qf.stepped_sine(qf.Isolator.paper(), Z, [om], settle_cycles=40, record_cycles=4)
    assert abs(sym.drift_per_cycle[0]) < 1e-3 * abs(sw.drift_per_cycle[0])


def test_payload_that_slides_warns_and_is_integrated():
    iso = qf.Isolator.paper().replace(static_load=12.0)
    with pytest.warns(qf.PayloadSlidesWarning, match=r"^the payload slides: static_load = 12.0"):
        tr = qf.simulate(iso, qf.harmonic_base(1e-12, 20.0), 0.05, fs_out=2000.0)
    # The slider snaps onto s_dn at once and slips down for good: m u'' + c u' = -(L - muN)
    # (base negligible), u = -(F/c) (t - (m/c)(1 - exp(-c t/m))), F = L - muN = 2 N.
    F, c, m, t = 2.0, iso.c, iso.m, tr.t
    exact = -(F / c) * (t - (m / c) * (1 - np.exp(-c * t / m)))
    assert tr.slipping.all()
    # integration error at rtol 1e-8 plus the 1e-12 m base: measured 1e-12 m; bound 1e-9 m
    np.testing.assert_allclose(tr.u, exact, rtol=0, atol=1e-9)
    s_dn = iso.slip_thresholds[0]
    np.testing.assert_allclose(tr.u - tr.w, s_dn, rtol=0, atol=1e-15)


def test_a_start_outside_the_stuck_band_is_refused_below_the_slip_force_as_without_a_load():
    """Below the slip force the contact holds the load, so a start whose spring force lies
    outside [L - muN, L + muN] is an inconsistent state: refused with the band in the message,
    as at L = 0 (it used to be moved silently onto the threshold with a load). On the band's
    edge it starts there; with L >= muN (the payload slides) it is moved onto the edge."""
    exc = qf.harmonic_base(1e-4, 20.0)
    for L in (0.0, 1e-9, 5.0):
        iso = qf.Isolator.paper().replace(static_load=L)
        s_dn, s_up = iso.slip_thresholds
        for s in (s_up * (1 + 1e-6), s_dn * (1 + 1e-6)):
            msg = r"u0 - w0 = .* allowed range is a spring deflection"
            with pytest.raises(ValueError, match=msg):
                qf.simulate(iso, exc, 0.01, initial=(s, 0.0, 0.0))
        # on the edge (the threshold itself): accepted, spring force at the slip level
        tr = qf.simulate(iso, exc, 0.01, fs_out=2000.0, initial=(s_up, 0.0, 0.0))
        assert tr.force[0] == pytest.approx(L + iso.slip_force, rel=1e-12)
    iso = qf.Isolator.paper().replace(static_load=12.0)
    s_dn, s_up = iso.slip_thresholds
    with pytest.warns(qf.PayloadSlidesWarning):
        tr = qf.simulate(iso, exc, 0.01, fs_out=2000.0, initial=(1.5 * s_up, 0.0, 0.0))
    # moved onto the upper edge (w0 shifted by -0.5 s_up), then the mode is decided there
    assert tr.u[0] == 1.5 * s_up
    assert tr.u[0] - tr.w[0] == pytest.approx(s_up, rel=1e-12)


def test_sink_rate_of_simulate_many_and_monte_carlo_against_direct_averages():
    iso = qf.Isolator.paper().with_deadweight()
    S0, band, dur, fs = qf.g2_per_hz(0.01), (1.0, 500.0), 2.0, 2000.0
    n = 4
    mc = qf.monte_carlo(
        iso, n, S0=S0, band=band, duration=dur, fs=fs, seed=3, threads=1, progress=False
    )
    excs = [qf.white_noise(S0, band, dur, fs, seed=3, run=i) for i in range(n)]
    runs = qf.simulate_many(iso, excs, dur - 1 / fs, fs_out=fs, threads=1)
    drift = np.array([r.w[-1] - r.w[0] for r in runs])
    rate = drift / (runs[0].t[-1] - runs[0].t[0])
    # the same runs integrated by simulate_many: the Monte Carlo sampler sees the same dense
    # output, measured equal to 1e-15 m; bound 1e-12 m/s.
    np.testing.assert_allclose(mc.drift, drift, rtol=0, atol=1e-12)
    assert mc.sink_rate_mean == pytest.approx(rate.mean(), rel=1e-9, abs=1e-13)
    assert mc.sink_rate_std == pytest.approx(rate.std(ddof=1), rel=1e-9, abs=1e-13)
    assert runs.sink_rate_mean == pytest.approx(rate.mean(), rel=1e-12, abs=1e-15)
    assert mc.sink_rate_mean < 0  # the payload sinks
    np.testing.assert_allclose(mc.wander[:, -1], [r.w[-1] for r in runs], rtol=0, atol=1e-12)
    assert mc.wander_std == pytest.approx(np.std([r.w[-1] for r in runs], ddof=1), rel=1e-9)
    assert np.all(np.diff(mc.wander_times) > 0)


# -- command line ----------------------------------------------------------------------------


def _cli(*args):
    import subprocess
    import sys

    return subprocess.run(
        [sys.executable, "-m", "qzsfric.cli", *args], capture_output=True, text=True, timeout=300
    )


def test_cli_config_accepts_and_validates_the_loads(tmp_path):
    import json

    cfg = tmp_path / "c.toml"
    cfg.write_text("[isolator]\nstatic_load = 9.81\npayload_mismatch = -0.25\n")
    out = tmp_path / "out"
    r = _cli("element", "--config", str(cfg), "--out", str(out), "--grid", "20", "--points", "51")
    assert r.returncode == 0, r.stderr
    params = json.loads((out / "parameters.json").read_text())
    assert params["static_load"] == 9.81 and params["payload_mismatch"] == -0.25
    cfg.write_text("[isolator]\nstatic_load = -1.0\n")
    r = _cli("element", "--config", str(cfg), "--out", str(out))
    assert r.returncode == 2
    assert r.stderr.strip().splitlines() == [
        "qzsfric: error: static_load = -1.0 is invalid: allowed range is 0 <= static_load < inf [N]"
    ]
    r = _cli("element", "--payload-mismatch", "nan", "--out", str(out))
    assert r.returncode == 2
    assert "payload_mismatch = nan is invalid" in r.stderr
