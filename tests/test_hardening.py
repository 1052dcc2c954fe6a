"""Hardening: no hangs (stiff or absurd requests are refused up front, long runs stop on
Ctrl-C), typed solver errors, and unusual but valid physics."""

import math
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest
import qzsfric as qf

PAPER = qf.Isolator.paper()


def test_stiff_request_is_refused_up_front_not_after_hours():
    iso = PAPER.replace(zeta=1e12)  # c/m = 2.8e14 1/s: ~1e15 explicit steps per second
    t0 = time.perf_counter()
    with pytest.raises(qf.IntegrationError, match="steps are needed") as ei:
        qf.simulate(iso, qf.harmonic_base(0.001, 10.0), t_end=10.0)
    assert time.perf_counter() - t0 < 1.0
    assert "reduce zeta" in str(ei.value)
    assert ei.value.t == 0.0 and isinstance(ei.value, qf.SolverError)
    with pytest.raises(qf.SolverError, match="steps are needed"):
        qf.stepped_sine(iso, 0.001, [1.0], 1, 1)


def test_impossible_monte_carlo_duration_is_refused_up_front():
    # Found by the long fuzz run (200,000 calls): duration 9e15 s at 2 kHz ran for 988 s
    # before this check, because every 4096-sample chunk was checked on its own. At least one
    # step per sample: 1.8e19 steps, far beyond max_steps = 2e9.
    t0 = time.perf_counter()
    with pytest.raises(qf.SolverError, match="max_steps") as e:
        qf.monte_carlo(
            qf.Isolator.paper(), 2, qf.g2_per_hz(0.1), duration=9e15, fs=2000.0, progress=False
        )
    assert time.perf_counter() - t0 < 5.0
    assert "duration" in str(e.value)


def test_denormal_amplitude_does_not_hang_the_continuation():
    t0 = time.perf_counter()
    try:
        qf.frf(PAPER, 5e-324, (1.0, 50.0), warn=False)
    except (ValueError, qf.SolverError):
        pass
    assert time.perf_counter() - t0 < 5.0


def test_ctrl_c_stops_a_long_simulation_promptly(tmp_path):
    script = tmp_path / "run.py"
    script.write_text(
        textwrap.dedent(
            """
        import signal
        signal.signal(signal.SIGINT, signal.default_int_handler)  # even if launched ignoring it
        import qzsfric as qf
        print("start", flush=True)
        try:
            qf.simulate(qf.Isolator.paper(), qf.harmonic_base(0.004, 20.0), t_end=1e6,
                        summary=True)
            print("finished", flush=True)
        except KeyboardInterrupt:
            print("interrupted", flush=True)
        """
        )
    )
    p = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, text=True)
    assert p.stdout.readline().strip() == "start"
    time.sleep(1.0)
    t0 = time.time()
    p.send_signal(signal.SIGINT)
    out, _ = p.communicate(timeout=30)
    assert out.strip() == "interrupted"
    assert time.time() - t0 < 1.5  # polled every 0.2 s of wall time


def test_ctrl_c_stops_a_long_multi_harmonic_continuation_promptly(tmp_path):
    # H = 40 with ds <= 0.005: ~4100 points at ~8 ms each (Hill on 162 x 162 per point), 33 s
    # uninterrupted on the development machine (measured), so the run is deep in the branch
    # loop when the signal arrives after 1.5 s.
    script = tmp_path / "run_mhb.py"
    script.write_text(
        textwrap.dedent(
            """
        import signal
        signal.signal(signal.SIGINT, signal.default_int_handler)  # even if launched ignoring it
        import qzsfric as qf
        iso = qf.Isolator.paper()
        wn = iso.omega_n
        o = qf.ContinuationOptions(ds_initial=0.005, ds_max=0.005, max_points=200_000)
        print("start", flush=True)
        try:
            qf.frf(iso, 0.055 * iso.a, (0.02 * wn, 0.6 * wn), harmonics=40, options=o,
                   warn=False)
            print("finished", flush=True)
        except KeyboardInterrupt:
            print("interrupted", flush=True)
        """
        )
    )
    p = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, text=True)
    assert p.stdout.readline().strip() == "start"
    time.sleep(1.5)
    t0 = time.time()
    p.send_signal(signal.SIGINT)
    out, _ = p.communicate(timeout=30)
    dt = time.time() - t0
    assert out.strip() == "interrupted"
    # The loop checks every 0.2 s of wall time, between Newton iterations and points (one
    # iteration or point costs ~10 ms at H = 40), so the stop takes <= ~0.25 s; the rest of
    # the bound is the interpreter's exit (measured in total: ~0.2 s).
    assert dt < 1.5, dt


def test_errors_are_typed_and_say_what_to_change():
    assert issubclass(qf.SolverError, RuntimeError)
    assert issubclass(qf.ConvergenceError, qf.SolverError)
    assert issubclass(qf.IntegrationError, qf.SolverError)
    # a start that cannot converge: bistable-like absurd geometry at a denormal amplitude
    iso = qf.Isolator(m=23.2, kv=1.5, kh=2.5e5, a=1e-12, L0=0.5, slip_force=math.inf)
    with pytest.raises(qf.ConvergenceError) as ei:
        qf.frf(iso, 1e-3, (1e-4, 1e4), warn=False)
    assert ei.value.omega == pytest.approx(1e-4) and "w_min" in str(ei.value)
    with pytest.raises(ValueError, match=r"zeta = -1.0 is invalid: allowed range is 0 <= zeta"):
        PAPER.replace(zeta=-1.0)
    with pytest.raises(ValueError, match=r"^omega = \(50.0, 10.0\) is invalid"):
        qf.frf(PAPER, 0.004, (50.0, 10.0))


def test_bistable_geometry_in_the_time_domain():
    # L0/a = 2.5 with kh = kv: k0 = -0.5 kv, two stable equilibria at +-s*.
    iso = PAPER.replace(L0=0.2, slip_force=math.inf)
    assert iso.is_bistable
    tr = qf.simulate(iso, qf.harmonic_base(0.002, 30.0), t_end=1.0)
    assert np.all(np.isfinite(tr.u))
    # with friction the threshold is located on g itself (not monotone): a slip force above
    # the spring's local extremum (205.5 N here) runs, slips, and |F| <= muN ...
    tr = qf.simulate(iso.replace(slip_force=600.0), qf.harmonic_base(0.05, 30.0), t_end=1.0)
    assert np.max(np.abs(tr.force)) <= 600.0 * (1 + 1e-12) and tr.slipping.any()
    # ... one that is reached where the spring's stiffness is negative is refused with the reason
    with pytest.raises(qf.SolverError, match="negative-stiffness range"):
        qf.simulate(iso.replace(slip_force=200.0), qf.harmonic_base(0.002, 30.0), t_end=1.0)


def test_slip_force_far_below_and_above_the_spring_force_range():
    lo = qf.simulate(PAPER.replace(slip_force=1e-6), qf.harmonic_base(0.004, 20.0), t_end=1.0)
    assert np.max(np.abs(lo.force)) <= 1e-6 * (1 + 1e-9) and lo.slipping.mean() > 0.9
    hi = qf.simulate(PAPER.replace(slip_force=1e6), qf.harmonic_base(0.004, 20.0), t_end=1.0)
    ref = qf.simulate(PAPER.without_friction(), qf.harmonic_base(0.004, 20.0), t_end=1.0)
    np.testing.assert_allclose(hi.u, ref.u, rtol=0, atol=1e-12)
    assert not hi.slipping.any()


def test_zero_damping_steady_states_found():
    r = qf.frf(
        PAPER.replace(zeta=0.0), 0.045 * PAPER.a, (0.02 * PAPER.omega_n, 0.4 * PAPER.omega_n)
    )
    assert r.status == "complete" and r.marginal.any()


def test_odd_symmetry_reversing_the_excitation_reverses_the_response():
    a = qf.simulate(
        PAPER, qf.sampled_base(np.sin(np.linspace(0, 60, 3001)) * 30.0, 1000.0), t_end=3.0
    )
    b = qf.simulate(
        PAPER, qf.sampled_base(-np.sin(np.linspace(0, 60, 3001)) * 30.0, 1000.0), t_end=3.0
    )
    np.testing.assert_allclose(b.u, -a.u, atol=1e-12)
    np.testing.assert_allclose(b.force, -a.force, atol=1e-9)
