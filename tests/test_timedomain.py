"""Time integration: cross-checks against independent computations (closed forms, scipy
solve_ivp with events, scipy.signal.lsim, fixed-step RK4, quadrature of the samples)."""

from __future__ import annotations

import math

import _eventint
import numpy as np
import pytest
import qzsfric as qf
from scipy import integrate, signal

ISO = qf.Isolator.paper()
A = ISO.a


def g_ref(iso: qf.Isolator, s):
    """QZS spring force written independently of the package."""
    return (iso.kv + iso.kh * (1.0 - iso.L0 / np.sqrt(s * s + iso.a**2))) * s


def G_ref(iso: qf.Isolator, s):
    """Spring energy int_0^s g = kv s^2/2 + kh (s^2/2 - L0 (sqrt(s^2 + a^2) - a))."""
    r = np.sqrt(s * s + iso.a**2)
    return 0.5 * iso.kv * s * s + iso.kh * (0.5 * s * s - iso.L0 * (r - iso.a))


# -- validation -----------------------------------------------------------------------------
@pytest.mark.parametrize(
    "call, name",
    [
        (lambda: qf.harmonic_base(-1.0, 10.0), "Z"),
        (lambda: qf.harmonic_base(0.01, 0.0), "omega"),
        (lambda: qf.sampled_base([1.0], 100.0), "len(acc)"),
        (lambda: qf.sampled_base([1.0, np.nan], 100.0), "acc[1]"),
        (lambda: qf.sampled_base([1.0, 2.0], -1.0), "fs"),
        (lambda: qf.simulate(ISO, qf.harmonic_base(0.01, 10.0), -1.0), "t_end"),
        (lambda: qf.simulate(ISO, qf.harmonic_base(0.01, 10.0), 1.0, rtol=2.0), "rtol"),
        (lambda: qf.simulate(ISO, qf.harmonic_base(0.01, 10.0), 1.0, atol=0.0), "atol"),
        (lambda: qf.simulate(ISO, qf.harmonic_base(0.01, 10.0), 1.0, fs_out=0.0), "fs_out"),
        (lambda: qf.simulate(ISO, qf.sampled_base(np.zeros(11), 10.0), 1.5), "t_end"),
        # Too many output samples: the default fs_out is named, with the way out.
        (lambda: qf.simulate(ISO, qf.harmonic_base(0.01, 100.0), 1e9), "fs_out"),
        (lambda: qf.stepped_sine(ISO, 0.0), "Z"),
        (lambda: qf.stepped_sine(ISO, 0.004, [10.0, -1.0]), "omegas[1]"),
        (lambda: qf.stepped_sine(ISO, 0.004, [10.0], record_cycles=0), "record_cycles"),
        (lambda: qf.stepped_sine(ISO, 0.004, [10.0], method="rk4"), "method"),
        (lambda: qf.simulate(ISO, qf.harmonic_base(0.01, 10.0), 1.0, method=None), "method"),
        (
            lambda: qf.simulate(ISO, qf.harmonic_base(0.01, 10.0), 1.0, initial=(0.1, 0, 0)),
            "u0 - w0",
        ),
    ],
)
def test_invalid_arguments_name_themselves(call, name):
    with pytest.raises(ValueError) as ei:
        call()
    msg = str(ei.value)
    assert msg.startswith(name) and "allowed" in msg, msg
    assert "  " not in msg, msg  # one line, no stray runs of spaces


def test_zeno_and_step_limits_raise_solver_error():
    with pytest.raises(qf.SolverError, match="max_steps"):
        qf.simulate(ISO, qf.harmonic_base(0.004, 25.0), 1.0, max_steps=10)


# -- invariants -----------------------------------------------------------------------------
def test_force_in_cone_w_continuous_and_modes_consistent():
    Z = 0.055 * A
    tr = qf.simulate(ISO, qf.harmonic_base(Z, 25.0), 20.0, fs_out=20000.0)
    assert tr.stats["stick_to_slip"] > 10
    # |F| <= slip force up to the rounding of g at the located threshold (a few ulps).
    assert np.abs(tr.force).max() <= ISO.slip_force * (1 + 1e-13)
    # In slip |F| = slip force exactly; in stick F = g(u - w) from the independent formula.
    np.testing.assert_array_equal(np.abs(tr.force[tr.slipping]), ISO.slip_force)
    st = ~tr.slipping
    np.testing.assert_allclose(
        tr.force[st], g_ref(ISO, tr.u[st] - tr.w[st]), rtol=1e-12, atol=1e-12
    )
    # w continuous: between samples it moves at most max|u'| dt (it is Lipschitz with w' = u').
    dt = 1 / 20000.0
    assert np.abs(np.diff(tr.w)).max() <= np.abs(tr.v).max() * dt * (1 + 1e-9)
    # w changes only while slipping (sample intervals with both ends stuck keep w exactly).
    both = st[1:] & st[:-1]
    stuck_dw = np.abs(np.diff(tr.w))[both]
    # Intervals containing a whole slip phase between two stuck samples may move w.
    assert np.count_nonzero(stuck_dw) <= tr.stats["stick_to_slip"]
    # Absolute acceleration = -(c u' + F)/m.
    np.testing.assert_allclose(tr.acc, -(ISO.c * tr.v + tr.force) / ISO.m, rtol=1e-14, atol=1e-12)
    # x = u + Z sin(omega t).
    np.testing.assert_allclose(tr.x, tr.u + Z * np.sin(25.0 * tr.t), rtol=0, atol=1e-15)


def test_energy_balance_internal_and_from_samples():
    """Input work = viscous + friction dissipation + change of stored energy."""
    Z, om = 0.055 * A, 24.0
    exc = qf.harmonic_base(Z, om)
    s = qf.simulate(ISO, exc, 10.0, rtol=1e-11, atol=1e-15, summary=True)
    assert s.dissipated_friction > 0.05 * s.work_in  # a genuinely stick-slip run
    # Gauss integrals of the dense output: exact for the interpolant, whose error is ~rtol.
    # Measured 7.4e-12 of work_in at rtol 1e-11; 3e-11 is a 4x margin.
    assert abs(s.energy_residual) <= 3e-11 * s.work_in, (s.energy_residual, s.work_in)
    # Independent: composite Simpson on 400 kHz samples, spring energy in closed form.
    fs = 400_000.0
    tr = qf.simulate(ISO, exc, 10.0, fs_out=fs, rtol=1e-11, atol=1e-15)
    zdd = -Z * om**2 * np.sin(om * tr.t)
    work = integrate.simpson(-ISO.m * zdd * tr.v, x=tr.t)
    visc = integrate.simpson(ISO.c * tr.v**2, x=tr.t)
    # F w' = slip_force |w'| while slipping; w is monotone inside each slip phase.
    fric = ISO.slip_force * np.abs(np.diff(tr.w)).sum()
    e0 = 0.0
    e1 = 0.5 * ISO.m * tr.v[-1] ** 2 + G_ref(ISO, tr.u[-1] - tr.w[-1])
    # Simpson's error at the kinks of the integrands (u''' jumps at every event, 2 per slip
    # phase) is ~ dt^3 |jump| per event, far below the integrator's here: the balance from the
    # samples measured 7.4e-12 of the work (the integrator's own residual), asserted 3e-11.
    assert abs(work - (visc + fric + e1 - e0)) <= 3e-11 * work
    # Each term against the Summary's Gauss integrals: measured 3.4e-15, 2.7e-15, 1.1e-14;
    # 1e-12 leaves a 100x margin for Simpson's kink error (a 1 % error in any term fails).
    np.testing.assert_allclose(
        [work, visc, fric], [s.work_in, s.dissipated_viscous, s.dissipated_friction], rtol=1e-12
    )
    # measured 4.1e-13 (the last sample's state against the run's end state)
    np.testing.assert_allclose(e1, s.energy_end, rtol=2e-12)
    assert s.energy_start == 0.0  # from rest


@pytest.mark.parametrize("base", ["harmonic", "sampled"])
def test_energy_balance_from_a_moving_and_strained_start(base):
    """energy_start from a non-rest initial state: m v0^2/2 + G(u0 - w0) in closed form, and
    the balance from 400 kHz samples closes only with it (a sizeable part of the input work)."""
    d = ISO.slip_deflection
    u0, v0, w0 = 0.7 * d + 2e-4, 0.8, 2e-4  # spring at 70 % of the slip deflection, moving
    if base == "harmonic":
        Z, om = 0.055 * A, 24.0
        exc = qf.harmonic_base(Z, om)

        def zdd_of(t):
            return -Z * om**2 * np.sin(om * t)
    else:
        rng = np.random.default_rng(5)
        acc = 3.0 * rng.standard_normal(2001)
        exc = qf.sampled_base(acc, 1000.0)

        def zdd_of(t):
            return np.interp(t, np.arange(acc.size) / 1000.0, acc)

    kw = dict(rtol=1e-11, atol=1e-15, initial=(u0, v0, w0))
    s = qf.simulate(ISO, exc, 2.0, summary=True, **kw)
    e0 = 0.5 * ISO.m * v0**2 + G_ref(ISO, u0 - w0)
    # measured 4.3e-15: G(s) cancels ~125-fold at exact QZS (kv s^2/2 against kh L0 (r - a)),
    # so a few hundred ulp of G are allowed; a 1 % error in either energy term fails
    assert s.energy_start == pytest.approx(e0, rel=1e-13)
    assert e0 > 0.3 * s.work_in and s.dissipated_friction > 0.2 * e0
    fs = 400_000.0
    tr = qf.simulate(ISO, exc, 2.0, fs_out=fs, **kw)
    assert tr.u[0] == u0 and tr.v[0] == v0 and tr.w[0] == w0
    work = integrate.simpson(-ISO.m * zdd_of(tr.t) * tr.v, x=tr.t)
    visc = integrate.simpson(ISO.c * tr.v**2, x=tr.t)
    fric = ISO.slip_force * np.abs(np.diff(tr.w)).sum()
    e1 = 0.5 * ISO.m * tr.v[-1] ** 2 + G_ref(ISO, tr.u[-1] - tr.w[-1])
    # Measured, relative to max(|work|, e0): harmonic 2.8e-12, sampled 1.0e-11 (both from the
    # samples and the Summary's own residual); asserted 5e-11.
    scale = max(abs(work), e0)
    assert abs(work - (visc + fric + e1 - e0)) <= 5e-11 * scale
    assert abs(s.energy_residual) <= 5e-11 * scale
    # The last sample (dense output at t_end) against the run's end state: measured 1.5e-13
    # (harmonic) and 8.3e-11 (sampled: Dormand-Prince's 4th-order interpolant, ~10 rtol).
    np.testing.assert_allclose(e1, s.energy_end, rtol=5e-10)


# -- against scipy solve_ivp with events ----------------------------------------------------
def _scipy_stick_slip(iso, Z, om, t_end, rtol=1e-12, atol=1e-16):
    """Reference: solve_ivp (DOP853) per mode with terminal events, restarted at each event."""
    m, c, sf = iso.m, iso.c, iso.slip_force
    zdd = lambda t: -Z * om**2 * math.sin(om * t)  # noqa: E731
    t, y, mode, w, sfz = 0.0, np.zeros(2), 0, 0.0, 0.0
    events = []
    while t < t_end and len(events) < 10_000:
        if mode == 0:

            def rhs(t, y, w=w):
                return [y[1], -zdd(t) - (c * y[1] + g_ref(iso, y[0] - w)) / m]

            def e_pos(t, y, w=w):
                return g_ref(iso, y[0] - w) - sf

            def e_neg(t, y, w=w):
                return -g_ref(iso, y[0] - w) - sf

            evs = [e_pos, e_neg]
        else:
            sig = mode

            def rhs(t, y, sig=sig):
                return [y[1], -zdd(t) - (c * y[1] + sig * sf) / m]

            def e_v(t, y):
                return y[1]

            e_v.direction = -sig
            evs = [e_v]
        for e in evs:
            e.terminal = True
            if mode == 0:
                e.direction = 1
        sol = integrate.solve_ivp(
            rhs, (t, t_end), y, method="DOP853", rtol=rtol, atol=atol, events=evs
        )
        if sol.status != 1:
            break
        k = next(i for i, te in enumerate(sol.t_events) if len(te))
        t = float(sol.t_events[k][0])
        y = np.array(sol.y_events[k][0])
        if mode == 0:
            sfz = y[0] - w
            mode = 1 if k == 0 else -1
        else:
            y[1] = 0.0
            w = y[0] - sfz
            mode = 0
        events.append((t, y[0], mode))
    return events


def test_event_times_and_states_match_scipy_solve_ivp():
    Z, om = 0.055 * A, 24.0
    ref = _scipy_stick_slip(ISO, Z, om, 1.5)
    tr = qf.simulate(ISO, qf.harmonic_base(Z, om), 1.5, rtol=1e-12, atol=1e-16, log_events=True)
    ev = tr.events
    sw = ev["from_mode"] != ev["to_mode"]
    t_ev, u_ev, to = ev["t"][sw], ev["u"][sw], ev["to_mode"][sw]
    assert len(ref) >= 10
    n = min(len(ref), len(t_ev))
    assert abs(len(ref) - len(t_ev)) <= 1
    r = np.array(ref[:n])
    np.testing.assert_array_equal(to[:n], r[:, 2].astype(int))
    # Both at rtol 1e-12: trajectories agree to ~1e-10 relative over 1.5 s; event times then
    # agree to du / |u'| ~ 1e-14 m / 1e-2 m/s, and at slip ends (u' = 0, slope u'') similarly
    # (measured: 2.7e-14 s, 2.2e-14 m over the 16 events; asserted 2e-13 s, 1e-13 m).
    assert n == len(ref) == len(t_ev) == 16
    np.testing.assert_allclose(t_ev[:n], r[:, 0], rtol=0, atol=2e-13)
    np.testing.assert_allclose(u_ev[:n], r[:, 1], rtol=0, atol=1e-13)


# -- linear isolator against the exact steady state -----------------------------------------
def test_linear_isolator_matches_exact_steady_state():
    lin = ISO.linear()
    Z = 0.004
    for om in (60.0, lin.omega_n, 300.0):
        T = 2 * math.pi / om
        tr = qf.simulate(lin, qf.harmonic_base(Z, om), 60.0, fs_out=64 / T, rtol=1e-11, atol=1e-15)
        # m u'' + c u' + k u = m om^2 Z sin(om t):  u = Im(U e^{i om t}).
        U = lin.m * om**2 * Z / (lin.kv - lin.m * om**2 + 1j * lin.c * om)
        last = tr.t > 60.0 - 3 * T  # transient decayed by exp(-zeta wn 57) ~ exp(-121)
        u_ex = np.imag(U * np.exp(1j * om * tr.t[last]))
        # Measured 5e-12 to 7e-11 of |U| at rtol 1e-11.
        np.testing.assert_allclose(tr.u[last], u_ex, rtol=0, atol=2e-9 * abs(U))
        # Absolute transmissibility |X|/Z = |k + i c om| / |k - m om^2 + i c om|.
        s = qf.simulate(lin, qf.harmonic_base(Z, om), 60.0, rtol=1e-11, atol=1e-15, summary=True)
        T_ex = abs(lin.kv + 1j * lin.c * om) / abs(lin.kv - lin.m * om**2 + 1j * lin.c * om)
        assert s.x1 / Z == pytest.approx(T_ex, rel=1e-8)


def test_sampled_base_matches_lsim_first_order_hold():
    """scipy.signal.lsim interpolates the input linearly and integrates the linear system
    exactly (matrix exponential): an independent FOH reference for the linear isolator."""
    lin = ISO.linear()
    fs = 2000.0
    rng = np.random.default_rng(1)
    b, a = signal.butter(4, [2.0, 200.0], btype="band", fs=fs)
    acc = signal.lfilter(b, a, rng.standard_normal(4001)) * 5.0
    tr = qf.simulate(lin, qf.sampled_base(acc, fs), 2.0, rtol=1e-11, atol=1e-15)
    sysm = signal.StateSpace(
        [[0, 1], [-lin.kv / lin.m, -lin.c / lin.m]], [[0], [-1]], [[1, 0]], [[0]]
    )
    _, u_ref, _ = signal.lsim(sysm, acc, np.arange(acc.size) / fs, interp=True)
    scale = np.abs(u_ref).max()
    # Both exact for the FOH input up to their tolerances (measured 1.5e-11 of max|u|).
    np.testing.assert_allclose(tr.u, u_ref, rtol=0, atol=1e-9 * scale)
    assert tr.stats["breaks"] >= acc.size - 2  # a step ends on every interior sample
    assert tr.stats["high_order"] == 0  # auto: Dormand-Prince 5(4) for a sampled base
    # DOP853 forced on the sampled base, with friction (events handed to DOPRI5): the same
    # FOH solution. Against lsim for the linear isolator, and against DOPRI5 with friction.
    t8 = qf.simulate(lin, qf.sampled_base(acc, fs), 2.0, rtol=1e-11, atol=1e-15, method="dop853")
    np.testing.assert_allclose(t8.u, u_ref, rtol=0, atol=1e-9 * scale)
    assert t8.stats["high_order"] > 0.9 * t8.stats["accepted"]
    fr, base = ISO.replace(slip_force=2.0), qf.sampled_base(10.0 * acc, fs)
    d5 = qf.simulate(fr, base, 2.0, rtol=1e-11, atol=1e-15, method="dopri5")
    d8 = qf.simulate(fr, base, 2.0, rtol=1e-11, atol=1e-15, method="dop853")
    assert d5.stats["events"] > 10 and d8.stats["handed"] > 0
    assert d5.stats["events"] == d8.stats["events"]
    # Both at rtol 1e-11: they differ by ~1e2 rtol at most (measured 5.5e-11 of max|u|).
    np.testing.assert_allclose(d8.u, d5.u, rtol=0, atol=1e-9 * np.abs(d5.u).max())


# -- steady first harmonic against brute-force RK4 ------------------------------------------
def _rk4_first_harmonic(iso, Z, om, t_end, n_per, cycles):
    """Fixed-step RK4 of the frictionless (stuck) system, |X1| over the last cycles."""
    T = 2 * math.pi / om
    n_steps = int(round(t_end / T)) * n_per
    h = T / n_per
    m, c = iso.m, iso.c

    def f(t, u, v):
        return v, Z * om**2 * math.sin(om * t) - (c * v + g_ref(iso, u)) / m

    u = v = 0.0
    keep = cycles * n_per
    us = np.empty(keep)
    for i in range(n_steps):
        t = i * h
        k1 = f(t, u, v)
        k2 = f(t + h / 2, u + h / 2 * k1[0], v + h / 2 * k1[1])
        k3 = f(t + h / 2, u + h / 2 * k2[0], v + h / 2 * k2[1])
        k4 = f(t + h, u + h * k3[0], v + h * k3[1])
        u += h / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
        v += h / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
        j = i + 1 - (n_steps - keep)
        if 0 <= j < keep:
            us[j] = u
    # us[j] is the state after step i = j + n_steps - keep - 1, at t = (j + n_steps - keep) h.
    tt = (np.arange(keep) + n_steps - keep) * h
    x = us + Z * np.sin(om * tt)
    # Rectangle rule over whole periods = exact DFT of the samples (spectrally accurate).
    return 2 * abs(np.mean(x * np.exp(-1j * om * tt)))


def test_stuck_branch_first_harmonic_matches_rk4():
    # 15 rad/s, Zhat = 0.035: lower stuck branch, a clean periodic response (at 40 rad/s the
    # QZS spring supports a 1/3 subharmonic that makes |X1| over 10 cycles ill-defined).
    Z, om = 0.035 * A, 15.0
    x1_rk4 = _rk4_first_harmonic(ISO, Z, om, 25.0, 400, 10)
    T = 2 * math.pi / om
    t_end = round(25.0 / T) * T
    s = qf.simulate(
        ISO,
        qf.harmonic_base(Z, om),
        t_end,
        rtol=1e-11,
        atol=1e-15,
        summary=True,
        harmonic_cycles=10,
    )
    assert s.stats["stick_to_slip"] == 0  # stuck branch: the friction element never slips
    # RK4 with 400 steps per period: global error ~ (om h)^4 / 120 ~ 1e-9 relative; the
    # transient decays as exp(-c t / 2m) = exp(-2.1 t): exp(-47) after 22 s.
    # Measured 2e-12.
    assert s.x1 == pytest.approx(x1_rk4, rel=1e-9)


# -- constructed event traps ----------------------------------------------------------------
def test_restart_on_threshold_and_grazing_from_python():
    lin = qf.Isolator(m=2.0, kv=8e3, kh=0.0, a=0.08, L0=0.16, slip_force=10.0, zeta=0.0)
    d = lin.slip_force / lin.kv
    wn = math.sqrt(lin.kv / lin.m)
    # Starting exactly on the threshold at rest, no forcing: s = d cos(wn t) grazes +-d.
    tr = qf.simulate(lin, qf.harmonic_base(0.0, 1.0), 2.0, fs_out=5000.0, initial=(d, 0.0, 0.0))
    assert tr.stats["stick_to_slip"] == 0
    # Default rtol 1e-8 over 20 undamped periods: phase error grows to ~20 * 2 pi * 1e-8.
    np.testing.assert_allclose(tr.u, d * np.cos(wn * tr.t), rtol=0, atol=2e-6 * d)
    # Amplitude 1e-9 above d: the slip is found although it lasts ~1e-5 of a period.
    amp = d * (1 + 1e-9)
    tr = qf.simulate(
        lin, qf.harmonic_base(0.0, 1.0), 0.2, initial=(0.0, amp * wn, 0.0), rtol=1e-12, atol=1e-18
    )
    assert tr.stats["stick_to_slip"] >= 1
    # ... and 1e-9 below it nothing happens.
    amp = d * (1 - 1e-9)
    tr = qf.simulate(
        lin, qf.harmonic_base(0.0, 1.0), 0.2, initial=(0.0, amp * wn, 0.0), rtol=1e-12, atol=1e-18
    )
    assert tr.stats["events"] == 0


# -- summary mode and sweep -----------------------------------------------------------------
def test_summary_statistics_equal_those_of_the_samples():
    fs = 5000.0
    rng = np.random.default_rng(3)
    b, a = signal.butter(4, [1.0, 500.0], btype="band", fs=fs)
    acc = signal.lfilter(b, a, rng.standard_normal(10001)) * 20.0
    exc = qf.sampled_base(acc, fs)
    tr = qf.simulate(ISO, exc, 2.0)
    s = qf.simulate(ISO, exc, 2.0, summary=True)
    assert s.n == tr.t.size
    assert s.rms_acc == pytest.approx(np.sqrt(np.mean(tr.acc**2)), rel=1e-12)
    assert s.mean_u == pytest.approx(np.mean(tr.u), rel=1e-10, abs=1e-15)
    assert s.max_abs_x == pytest.approx(np.abs(tr.x).max(), rel=1e-14)
    assert s.max_abs_force == pytest.approx(np.abs(tr.force).max(), rel=1e-14)
    assert s.slip_fraction == pytest.approx(tr.stats["slip_time"] / 2.0)
    assert s.stats["accepted"] == tr.stats["accepted"]


def test_sweep_dop853_and_dopri5_agree_and_dop853_takes_fewer_steps():
    # Consistency check between the package's two methods (validation against a separate
    # integrator: test_stepped_sine_outputs_against_a_separately_written_event_integrator).
    # Two integrations of the same sweep (20 -> 26 -> 20 rad/s, where the slider
    # sticks and slips): DOPRI5 throughout, and DOP853 handing every step that may hold an
    # event to DOPRI5. At rtol 1e-10 both are within ~1e-8 of the exact sweep, so X_max, the
    # first harmonic and the slip flags must agree to 1e-6 (relative; the sweep's X_max has a
    # sensitivity of ~100 to the state at jumps).
    om = np.concatenate([np.arange(200, 261), np.arange(259, 199, -1)]) / 10.0
    Z = 0.055 * A
    a = qf.stepped_sine(ISO, Z, om, rtol=1e-10, atol=1e-14, method="dopri5")
    b = qf.stepped_sine(ISO, Z, om, rtol=1e-10, atol=1e-14, method="dop853")
    c = qf.stepped_sine(ISO, Z, om, rtol=1e-10, atol=1e-14)  # auto: DOP853 for harmonic
    assert a.slipped.any() and not a.slipped.all()
    np.testing.assert_array_equal(a.slipped, b.slipped)
    np.testing.assert_allclose(b.X_max, a.X_max, rtol=1e-6)
    np.testing.assert_allclose(np.abs(b.X1), np.abs(a.X1), rtol=1e-6)
    np.testing.assert_array_equal(b.X_max, c.X_max)
    assert a.stats["high_order"] == 0 and b.stats["high_order"] > 0 and b.stats["handed"] > 0
    assert 3 * b.stats["accepted"] < a.stats["accepted"], (a.stats, b.stats)


def test_stepped_sine_protocol_and_against_single_runs():
    om = qf.paper_omegas()
    assert om.size == 941 and om[0] == 3.0 and om[470] == pytest.approx(50.0) and om[-1] == 3.0
    Z = 0.055 * A
    sub = np.arange(200, 261) / 10.0  # 20 -> 26 rad/s
    sw = qf.stepped_sine(ISO, Z, sub, history_per_cycle=32)
    assert sw.omega.size == sub.size and np.all(sw.cycles == 15)
    assert np.all(sw.X_max >= sw.X_half_pp * (1 - 1e-9))
    # History: continuous x and time increasing across steps (state carried over).
    h = sw.history
    assert np.all(np.diff(h["t"]) > 0)
    assert np.abs(np.diff(h["x"])).max() < 0.2 * np.abs(h["x"]).max()
    assert np.abs(h["force"]).max() <= ISO.slip_force * (1 + 1e-13)
    # First step from rest equals a plain simulate over the same 15 cycles: |X1| over cycles
    # 11..15 from the summary mode (same integrator, same steps).
    T = 2 * math.pi / sub[0]
    s = qf.simulate(ISO, qf.harmonic_base(Z, sub[0]), 15 * T, summary=True, harmonic_cycles=5)
    assert sw.X1[0] == pytest.approx(s.x1, rel=1e-9)
    # Converged option: more cycles and a steadier first harmonic.
    sc = qf.stepped_sine(ISO, Z, [20.0, 21.0], until_converged=True, conv_tol=1e-6)
    assert np.all(sc.cycles >= 15)


def test_helpers_fig6_fig7():
    Z = 0.055 * A
    t, F, om = qf.friction_force_history(ISO, Z, [20.0, 21.0], points_per_cycle=16)
    assert t.size == F.size == om.size == 2 * 15 * 16
    u, Fl = qf.steady_hysteresis_loop(ISO, Z, 0.155 * ISO.omega_n, cycles=60, n=128)
    assert u.size == Fl.size == 129
    assert np.abs(Fl).max() <= ISO.slip_force * (1 + 1e-13)
    # Closed loop: the last point repeats the first after one period (steady state).
    assert abs(u[-1] - u[0]) < 1e-6 * np.ptp(u)


def test_sweep_keeps_the_mass_velocity_continuous_across_frequency_steps():
    """The base phase is continuous but its velocity jumps by Z (w2 - w1); the mass has inertia,
    so x and x' must be continuous (u' jumps instead)."""
    Z = 0.055 * A
    w1, w2 = 20.0, 30.0
    n = 4000
    sw = qf.stepped_sine(ISO, Z, [w1, w2], history_per_cycle=n, rtol=1e-12, atol=1e-16)
    h = sw.history
    t, x = h["t"], h["x"]
    k = 15 * n  # first sample of the second step, exactly at the boundary
    t_a = t[k]
    assert h["omega"][k] == w2 and h["omega"][k - 1] == w1
    dt1, dt2 = t_a - t[k - 1], t[k + 1] - t_a
    # Second-order one-sided differences; truncation ~ x''' dt^2 / 3 ~ 1e-6 m/s here.
    left = (3 * x[k] - 4 * x[k - 1] + x[k - 2]) / (2 * dt1)
    right = (-3 * x[k] + 4 * x[k + 1] - x[k + 2]) / (2 * dt2)
    jump_if_u_dot_continuous = Z * (w2 - w1)  # 0.044 m/s
    assert abs(left - right) < 1e-3 * jump_if_u_dot_continuous, (left, right)


def test_simulate_many_is_bit_for_bit_simulate_whatever_lanes_and_threads():
    # Five noise records and a harmonic base, Table 1 with 10 N (events in every record):
    # the interleaved runs take exactly the steps of the runs alone.
    iso = qf.Isolator.paper()
    excs = [
        qf.white_noise(qf.g2_per_hz(0.1), (1.0, 500.0), 2.0, 5000.0, seed=4, run=i)
        for i in range(5)
    ]
    excs.append(qf.harmonic_base(0.055 * iso.a, 20.0))
    alone = [qf.simulate(iso, e, 1.5) for e in excs]
    assert all(t.stats["events"] > 0 for t in alone[:5])
    for lanes, threads in [(1, 1), (2, 2), (4, 1), (8, 2)]:
        many = qf.simulate_many(iso, excs, 1.5, lanes=lanes, threads=threads)
        for a, m in zip(alone, many, strict=True):
            for name in ("t", "x", "u", "v", "w", "force", "acc", "slipping"):
                np.testing.assert_array_equal(getattr(m, name), getattr(a, name))
            assert m.stats == a.stats
    s_alone = [qf.simulate(iso, e, 1.5, summary=True, t_stat=0.5) for e in excs]
    s_many = qf.simulate_many(iso, excs, 1.5, summary=True, t_stat=0.5)
    for a, m in zip(s_alone, s_many, strict=True):
        assert m.rms_acc == a.rms_acc and m.work_in == a.work_in and m.stats == a.stats


@pytest.mark.parametrize(
    "kwargs,err,fragment",
    [
        (dict(excs=[]), ValueError, "excs = \\[\\]"),
        (dict(excs=[None]), TypeError, "excs\\[0\\]"),
        (dict(lanes=3), ValueError, "lanes = 3"),
        (dict(threads=0), ValueError, "threads = 0"),
        (dict(t_end=5.0), ValueError, "excs\\[1\\]"),
        (dict(rtol=2.0), ValueError, "rtol = 2.0"),
    ],
)
def test_simulate_many_bad_inputs(kwargs, err, fragment):
    iso = qf.Isolator.paper()
    base = [
        qf.harmonic_base(0.001, 10.0),
        qf.sampled_base(np.zeros(1001), 1000.0),  # last sample at 1 s
    ]
    args = dict(excs=base, t_end=0.5)
    args.update(kwargs)
    with pytest.raises(err, match=fragment):
        qf.simulate_many(iso, **args)


def test_stepped_sine_outputs_against_a_separately_written_event_integrator():
    """Every per-step field of a Sweep (the Fig 5 data) against the protocol re-run step by
    step with scipy solve_ivp and event restarts (tests/_eventint.py): a stuck step (18 rad/s)
    and three stick-slip steps up and down (23 -> 24.5 -> 23 rad/s), Zhat = 0.055."""
    Z = 0.055 * A
    om = [18.0, 23.0, 24.5, 23.0]
    ref = _eventint.stepped_sine(ISO, Z, om, 10, 5, points_per_cycle=2000, rtol=1e-10, atol=1e-14)
    sw = qf.stepped_sine(ISO, Z, om)
    np.testing.assert_array_equal(sw.slipped, ref["slipped"])
    np.testing.assert_array_equal(sw.slipped, [False, True, True, True])
    np.testing.assert_array_equal(sw.events, ref["events"])  # 0, 57, 59, 61
    np.testing.assert_array_equal(sw.cycles, 15)
    # First harmonics: measured 4.3e-8 (T_abs) and 7.0e-8 (T_rel) relative at the default
    # rtol 1e-8; asserted 1e-6.
    np.testing.assert_allclose(sw.T_abs, ref["X1"] / Z, rtol=1e-6)
    np.testing.assert_allclose(sw.T_rel, ref["U1"] / Z, rtol=1e-6)
    np.testing.assert_allclose(sw.X1, ref["X1"], rtol=1e-6)
    np.testing.assert_allclose(sw.U1, ref["U1"], rtol=1e-6)
    # Extremes and mean from the sweep's 64 samples per cycle (parabolic refinement of the
    # peaks) against 2000 per cycle: measured 1.8e-5 relative (X_max, X_half_pp) and 4e-7 of
    # X1 (x_mean); asserted 1e-4 and 1e-5 of X1.
    np.testing.assert_allclose(sw.X_max, ref["X_max"], rtol=1e-4)
    np.testing.assert_allclose(sw.X_half_pp, ref["X_half_pp"], rtol=1e-4)
    np.testing.assert_allclose(sw.T_abs_pp, ref["X_half_pp"] / Z, rtol=1e-4)
    np.testing.assert_allclose(sw.x_mean, ref["x_mean"], rtol=0, atol=1e-5 * ref["X1"].min())
    assert np.all(np.abs(sw.x_mean[1:]) > 0.03 * sw.X1[1:])  # the slider's offset (~5 %)
    df = sw.to_dataframe()
    np.testing.assert_array_equal(df["T_abs"], sw.T_abs)
    np.testing.assert_array_equal(df["T_rel"], sw.T_rel)
