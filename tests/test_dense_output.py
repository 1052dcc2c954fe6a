"""Sampled output of the time integrator against independent solutions.

Dense output inside long DOP853 steps (harmonic base, default method) against step end points
and against scipy's DOP853 at rtol 1e-13 on the same ODE written here; stick -> slip events
inside such steps against scipy's event location; sample counts and times of the output grid;
the smallest slip force accepted. (The clamp of a stuck contact's reported force to the slip
force is tested in Rust, `stuck_force_is_clamped_to_the_friction_cone`, where the rounding
case can be built exactly.)
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import qzsfric as qf
from scipy.integrate import solve_ivp

# The issue's case: slowly forced (Omega = 0.01), stiff-ish (|lambda| ~ 57 rad/s), no friction.
ISSUE = qf.Isolator(
    m=1.0, kv=16384.0, kh=16384.0, a=0.0625, L0=0.1125, slip_force=math.inf, zeta=0.02
)
ISSUE_Z, ISSUE_OMEGA, ISSUE_ATOL = 0.003125, 1.28, 3.125e-15


def spring(iso: qf.Isolator, s):
    """g(s) = (kv + kh (1 - L0 / sqrt(s^2 + a^2))) s [N], written out independently."""
    return (iso.kv + iso.kh * (1.0 - iso.L0 / np.sqrt(s * s + iso.a**2))) * s


def spring_energy(iso: qf.Isolator, s):
    """G(s) = int_0^s g = (kv + kh) s^2 / 2 - kh L0 (sqrt(s^2 + a^2) - a) [J], the difference
    written as s^2 / (sqrt(s^2 + a^2) + a) (no cancellation at |s| << a)."""
    r = np.sqrt(s * s + iso.a**2)
    return 0.5 * (iso.kv + iso.kh) * s * s - iso.kh * iso.L0 * s * s / (r + iso.a)


def stuck_rhs(iso: qf.Isolator, Z: float, om: float):
    """m u'' + c u' + g(u) = -m z'', z = Z sin(om t), augmented by W' = -m z'' u' (work of the
    base forcing) and D' = c u'^2 (viscous dissipation)."""
    m, c = iso.m, iso.c

    def f(t, y):
        zdd = -Z * om * om * math.sin(om * t)
        return [y[1], (-c * y[1] - spring(iso, y[0])) / m - zdd, -m * zdd * y[1], c * y[1] ** 2]

    return f


def reference(iso: qf.Isolator, Z: float, om: float, t_end: float, ts: np.ndarray) -> np.ndarray:
    """(u, u', W, D) at ts from rest, scipy DOP853 at rtol 1e-13 (atol negligible)."""
    sol = solve_ivp(
        stuck_rhs(iso, Z, om),
        (0.0, t_end),
        [0.0] * 4,
        method="DOP853",
        rtol=1e-13,
        atol=1e-30,
        t_eval=ts,
    )
    assert sol.success
    return sol.y


def family(seed: int, zeta: tuple[float, float] = (0.01, 0.05)):
    """A damped, slowly forced (Omega = omega / omega_n in [0.005, 0.03]) monotone isolator:
    kv in [2^12, 2^16] N/m, kh / kv in [0.5, 1.5], k(0) = kv (1 - f) > 0 with f in [0.2, 0.9]."""
    rng = np.random.default_rng(seed)
    kv = 2.0 ** rng.uniform(12, 16)
    kh = kv * rng.uniform(0.5, 1.5)
    a = rng.uniform(0.05, 0.1)
    L0 = a * (1.0 + rng.uniform(0.2, 0.9) * kv / kh)
    iso = qf.Isolator(m=1.0, kv=kv, kh=kh, a=a, L0=L0, slip_force=math.inf, zeta=rng.uniform(*zeta))
    return iso, 0.05 * a, rng.uniform(0.005, 0.03) * iso.omega_n


CASES = [(ISSUE, ISSUE_Z, ISSUE_OMEGA, 30, ISSUE_ATOL)] + [
    (*family(seed), 3, None) for seed in range(4)
]


@pytest.fixture(scope="module", params=range(len(CASES)), ids=lambda i: f"case{i}")
def case(request):
    iso, Z, om, ncyc, atol = CASES[request.param]
    T = 2.0 * math.pi / om
    t_end, fs = ncyc * T, 64.0 / T
    ts = np.minimum(np.arange(ncyc * 64 + 1) / fs, t_end)
    return iso, Z, om, t_end, fs, atol, reference(iso, Z, om, t_end, ts)


def test_issue_case_dense_output_equals_a_run_ending_at_the_sample():
    """The issue's sample inside a long DOP853 step against a run ending exactly there (whose
    last value is a step end point) and DOPRI5: before the fix -7.3414488e-7 vs -7.3416416e-7
    (2.6e-5 relative); measured now 3.7e-14 relative to the end run and 3.1e-11 to DOPRI5 (its
    own error at this tolerance). Bound: 1e-9 relative for both."""
    T = 2.0 * math.pi / ISSUE_OMEGA
    exc = qf.harmonic_base(ISSUE_Z, ISSUE_OMEGA)
    kw = dict(rtol=1e-10, atol=ISSUE_ATOL)
    tr = qf.simulate(ISSUE, exc, 30 * T, fs_out=64 / T, **kw)
    i = int(np.argmin(np.abs(tr.t - 120.6476)))
    end = qf.simulate(ISSUE, exc, tr.t[i], fs_out=None, **kw)
    dp5 = qf.simulate(ISSUE, exc, 30 * T, fs_out=64 / T, method="dopri5", **kw)
    assert tr.stats["high_order"] == tr.stats["accepted"]
    assert abs(end.t[-1] - tr.t[i]) <= 1e-15 * tr.t[i]
    assert abs(tr.u[i] - end.u[-1]) <= 1e-9 * abs(end.u[-1])
    assert abs(tr.u[i] - dp5.u[i]) <= 1e-9 * abs(dp5.u[i])


@pytest.mark.parametrize("friction", ["free", "stuck"])
@pytest.mark.parametrize("rtol", [1e-8, 1e-10])
def test_sampled_output_against_scipy(case, rtol, friction):
    """Sampled u, u' at 64 points per period against scipy DOP853 (rtol 1e-13), frictionless
    and stuck (slip force 1e3 times the peak spring force: the friction paths of the driver).

    Tolerance scale per component: tol = rtol + atol / max|y| (atol = 1e-3 rtol max|u| in the
    family, the issue's 3.125e-15 in its case). Measured max error / (max|y| tol) over the
    cases: u 0.84, u' 6.3 (before the fix: u up to 1.2e5, u' up to 2.9e6 at rtol 1e-10, 300 and
    2.3e4 in the family). Bounds: u 5, u' 25 (about 4x margin)."""
    iso, Z, om, t_end, fs, atol, y = case
    umax, vmax = np.abs(y[0]).max(), np.abs(y[1]).max()
    sf = math.inf if friction == "free" else 1e3 * float(spring(iso, umax))
    at = atol if atol is not None else 1e-3 * rtol * umax
    tr = qf.simulate(
        iso.replace(slip_force=sf), qf.harmonic_base(Z, om), t_end, fs_out=fs, rtol=rtol, atol=at
    )
    assert tr.t.size == y.shape[1]
    assert tr.stats["high_order"] > 0 and tr.stats["stick_to_slip"] == 0
    eu = np.abs(tr.u - y[0]).max() / (umax * (rtol + at / umax))
    ev = np.abs(tr.v - y[1]).max() / (vmax * (rtol + at / vmax))
    assert eu <= 5.0, eu
    assert ev <= 25.0, ev


@pytest.mark.parametrize("rtol", [1e-8, 1e-10])
def test_summary_energies_against_scipy(case, rtol):
    """work_in and the viscous dissipation against scipy's integrals W, D of the augmented ODE,
    and the energy residual, relative to the energy scale max W + max D. Measured: at most
    1.3e-2 rtol (before the fix: up to 3.9e4 rtol at rtol 1e-10). Bound: 0.1 rtol."""
    iso, Z, om, t_end, fs, atol, y = case
    umax = np.abs(y[0]).max()
    at = atol if atol is not None else 1e-3 * rtol * umax
    sm = qf.simulate(
        iso, qf.harmonic_base(Z, om), t_end, fs_out=fs, rtol=rtol, atol=at, summary=True
    )
    scale = y[2].max() + y[3].max()
    e_end = 0.5 * iso.m * y[1][-1] ** 2 + spring_energy(iso, y[0][-1])
    assert abs(sm.work_in - y[2][-1]) <= 0.1 * rtol * scale
    assert abs(sm.dissipated_viscous - y[3][-1]) <= 0.1 * rtol * scale
    assert abs(sm.energy_end - e_end) <= 0.1 * rtol * scale
    assert abs(sm.energy_residual) <= 0.1 * rtol * scale


def first_peak(iso: qf.Isolator, Z: float, om: float, t_end: float) -> tuple[float, float]:
    """(max |u|, its time) over [0, t_end] of the stuck (w = 0) motion from rest: scipy DOP853
    at rtol 1e-13 with the extrema located as events u' = 0."""
    f = stuck_rhs(iso, Z, om)
    sol = solve_ivp(
        lambda t, y: f(t, y)[:2],
        (0.0, t_end),
        [0.0, 0.0],
        method="DOP853",
        rtol=1e-13,
        atol=1e-30,
        events=lambda t, y: y[1],
    )
    te, ye = sol.t_events[0], sol.y_events[0]
    j = int(np.argmax(np.abs(ye[:, 0])))
    return float(abs(ye[j, 0])), float(te[j])


def first_threshold_crossing(iso: qf.Isolator, Z: float, om: float, t_end: float, d: float):
    """First time |u| = d of the stuck motion (scipy DOP853 rtol 1e-13, event location), or
    None."""
    f = stuck_rhs(iso, Z, om)
    sol = solve_ivp(
        lambda t, y: f(t, y)[:2],
        (0.0, t_end),
        [0.0, 0.0],
        method="DOP853",
        rtol=1e-13,
        atol=1e-30,
        events=[lambda t, y: y[0] - d, lambda t, y: y[0] + d],
    )
    ts = np.concatenate(sol.t_events)
    return float(ts.min()) if ts.size else None


EVENT_CASES = [
    (seed, margin, rtol)
    for seed, margin, rtol in zip(
        range(8),
        [1e-6, 1e-5, 1e-4, 1e-3] * 2,
        [1e-10, 1e-8, 1e-10, 1e-8, 1e-8, 1e-10, 1e-8, 1e-10],
        strict=True,
    )
]


@pytest.mark.parametrize("seed,margin,rtol", EVENT_CASES)
def test_stick_slip_event_inside_long_dop853_steps(seed, margin, rtol):
    """Damped (zeta 0.1..0.3: the start transient is gone by the peak), slowly forced stuck
    runs over half a period, whose only peak of the spring stretch lies inside long DOP853
    steps (h |lambda| up to 2.9).

    Peak above the slip deflection d by the relative margin (slip_force = g(peak / (1 +
    margin))): the DOP853 step that may hold the crossing is handed to DOPRI5, and the stick ->
    slip event is reported at the time scipy's event location finds. Time scale of the error:
    rtol / (omega sqrt(2 margin)), a stretch error of rtol times the peak over the slope of the
    stretch at the crossing (~ peak omega sqrt(2 margin)); measured |error| at most 2.4e-3 of
    it over these cases. Bound: 0.02 of it. Peak below d by the same margin (slip_force =
    g(peak (1 + margin))): no event at all, not even a kept (grazing) one."""
    iso, Z, om = family(100 + seed, zeta=(0.1, 0.3))
    t_end = 0.5 * 2.0 * math.pi / om
    peak, t_peak = first_peak(iso, Z, om, t_end)
    assert 0.2 * t_end < t_peak < 0.8 * t_end
    at = 1e-3 * rtol * peak
    exc = qf.harmonic_base(Z, om)

    d = peak / (1.0 + margin)
    t_ref = first_threshold_crossing(iso, Z, om, t_end, d)
    assert t_ref is not None
    above = iso.replace(slip_force=float(spring(iso, d)))
    tr = qf.simulate(above, exc, t_end, rtol=rtol, atol=at, log_events=True)
    st, ev = tr.stats, tr.events
    assert st["high_order"] > 0 and st["stick_to_slip"] >= 1 and st["handed"] >= 1
    j = int(np.flatnonzero((ev["from_mode"] == 0) & (ev["to_mode"] != 0))[0])
    assert np.all(ev["t"][:j] >= t_ref)  # no earlier (kept) event either
    bound = 0.02 * rtol / (om * math.sqrt(2.0 * margin))
    assert abs(ev["t"][j] - t_ref) <= bound, (ev["t"][j] - t_ref, bound)

    below = iso.replace(slip_force=float(spring(iso, peak * (1.0 + margin))))
    assert first_threshold_crossing(iso, Z, om, t_end, peak * (1.0 + margin)) is None
    tr = qf.simulate(below, exc, t_end, rtol=rtol, atol=at, log_events=True)
    assert tr.stats["high_order"] > 0
    assert tr.stats["events"] == 0 and tr.events["t"].size == 0
    assert not tr.slipping.any()


def test_last_sample_of_a_whole_number_of_periods_is_kept():
    """31 periods at 64 samples per period: 31 * 64 + 1 samples, the last at t_end (the issue's
    example: t_end fs rounds to 1983.9999999999998 and 1984 / fs lies an ulp above t_end; it
    returned 1984 samples ending one sample early)."""
    T = 2.0 * math.pi / 16.11
    tr = qf.simulate(qf.Isolator.paper(), qf.harmonic_base(0.0044, 16.11), 31 * T, fs_out=64 / T)
    assert tr.t.size == 1985
    assert tr.t[-1] == 31 * T
    assert np.all(np.diff(tr.t) > 0)


def test_sample_counts_over_frequencies_lengths_and_isolators():
    """fs_out = 64 / T, t_end = n T: exactly 64 n + 1 samples, the last at t_end to an ulp and
    never beyond it, times j / fs_out otherwise; for 80 frequencies over 15..30 rad/s (paper
    isolator, several n) and 24 seeded random isolators (summary mode counts alike)."""
    iso = qf.Isolator.paper()
    rng = np.random.default_rng(7)
    runs = [(iso, w, n) for w in np.linspace(15.0, 30.0, 80) for n in ([1, 3] if w > 28 else [1])]
    runs += [(iso, 16.11, n) for n in (2, 5, 31)]
    for _ in range(24):
        kv = 10 ** rng.uniform(3, 5)
        kh, a = kv * rng.uniform(0.1, 1.5), rng.uniform(0.05, 0.1)
        rand = qf.Isolator(
            m=10 ** rng.uniform(-1, 1),
            kv=kv,
            kh=kh,
            a=a,
            L0=a * (1.0 + rng.uniform(0.0, 0.9) * kv / kh),
            slip_force=10 ** rng.uniform(-1, 2),
            zeta=rng.uniform(0.01, 0.1),
        )
        runs.append((rand, rng.uniform(0.5, 2.0) * rand.omega_n, int(rng.integers(1, 4))))
    for iso_, w, n in runs:
        T = 2.0 * math.pi / w
        t_end, fs = n * T, 64 / T
        tr = qf.simulate(iso_, qf.harmonic_base(1e-3, w), t_end, fs_out=fs)
        assert tr.t.size == 64 * n + 1, (w, n)
        assert tr.t[-1] <= t_end and t_end - tr.t[-1] <= 2e-16 * t_end
        np.testing.assert_array_equal(tr.t[:-1], np.arange(64 * n) / fs)
    sm = qf.simulate(
        iso,
        qf.harmonic_base(0.0044, 16.11),
        31 * 2 * math.pi / 16.11,
        fs_out=64 / (2 * math.pi / 16.11),
        summary=True,
    )
    assert sm.n == 1985


def test_steady_hysteresis_loop_is_exactly_one_period():
    """n + 1 points spanning one period: against the trajectory's last period selected by time
    (t >= t_end - T to within rounding), at frequencies where t_end fs rounds below an
    integer."""
    iso = qf.Isolator.paper()
    for w in (16.11, 21.3, 27.9):
        T = 2.0 * math.pi / w
        u, F = qf.steady_hysteresis_loop(iso, 0.0044, w, cycles=31, n=64)
        assert u.size == F.size == 65
        tr = qf.simulate(
            iso, qf.harmonic_base(0.0044, w), 31 * T, fs_out=64 / T, rtol=1e-10, atol=1e-14
        )
        sel = tr.t >= 30 * T * (1 - 1e-14)
        assert sel.sum() == 65
        np.testing.assert_array_equal(u, tr.u[sel])
        np.testing.assert_array_equal(F, tr.force[sel])


@pytest.mark.parametrize("sf", [1e-100, 1e-200, 5e-324, 2.2e-308, 0.0, -1.0])
def test_tiny_slip_force_is_refused_up_front(sf):
    """slip_force <= 1e-100 N (subnormal ones included) can only end in a Zeno cascade: refused
    by Isolator with a one-line ValueError naming slip_force, its value and the range."""
    with pytest.raises(ValueError) as e:
        qf.Isolator(slip_force=sf)
    msg = str(e.value)
    assert "\n" not in msg and len(msg) < 240
    assert msg.startswith(f"slip_force = {sf!r}") and "1e-100 < slip_force <= inf" in msg
    with pytest.raises(ValueError, match="slip_force"):
        qf.Isolator.paper().replace(slip_force=sf)


def test_smallest_accepted_slip_force_runs():
    """Just above the limit the isolator is accepted and a run from rest ends cleanly or in the
    explained Zeno error, never in a crash (1e-20 N: runs; measured 19 events in 2 s)."""
    iso = qf.Isolator.paper().replace(slip_force=1e-99)
    assert iso.slip_force == 1e-99
    tr = qf.simulate(
        qf.Isolator.paper().replace(slip_force=1e-20), qf.harmonic_base(0.0044, 16.11), 2.0
    )
    assert np.abs(tr.force).max() <= 1e-20
