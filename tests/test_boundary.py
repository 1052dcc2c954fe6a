"""The typed Rust-Python boundary: what qzsfric._core takes and returns, and which Python
exception each core error becomes (the Rust side is unit-tested in rust/src/error.rs)."""

import pickle
import subprocess
import sys
import textwrap

import numpy as np
import pytest
import qzsfric as qf
from qzsfric import _core

PAPER = qf.Isolator.paper()

# Runs in a child process: once warmed up (modules loaded, one small run done), its address
# space is capped at the current size plus 1 MB, so the operating system refuses the 2 MiB
# stacks of new threads: building the thread pool fails, which is no numerical failure and no
# fault of the input.
_STARVED = textwrap.dedent(
    """
    import pickle, resource, sys
    import qzsfric as qf
    from qzsfric import _core
    from qzsfric.montecarlo import _Config
    from qzsfric.timedomain import _Parallel

    iso = qf.Isolator.paper()
    excs = [qf.harmonic_base(0.004, 10.0)] * 2
    qf.simulate_many(iso, excs, 0.2, threads=1)
    cfg = _Config(iso._params, 1e-3, (1.0, 100.0), 0.5, 500.0, 0, 64, 32, 1e-8, 1e-12, 0.0)
    _core.mc_chunk(iso, cfg, (0, 1), _Parallel(1, 1))
    calls = {
        "simulate_many": lambda: qf.simulate_many(iso, excs, 0.2, threads=64),
        "mc_chunk": lambda: _core.mc_chunk(iso, cfg, (0, 64), _Parallel(64, 1)),
    }
    status = [l for l in open("/proc/self/status") if l.startswith("VmSize")]
    vm = int(status[0].split()[1]) * 1024
    resource.setrlimit(resource.RLIMIT_AS, (vm + 2**20, resource.RLIM_INFINITY))
    out = {}
    for name, call in calls.items():
        try:
            call()
            out[name] = None
        except BaseException as e:
            out[name] = (type(e), str(e), pickle.dumps(e))
    resource.setrlimit(resource.RLIMIT_AS, (resource.RLIM_INFINITY, resource.RLIM_INFINITY))
    sys.stdout.buffer.write(pickle.dumps(out))
    """
)


def test_a_thread_pool_the_os_refuses_is_an_internal_error_not_a_solver_error():
    r = subprocess.run([sys.executable, "-c", _STARVED], capture_output=True, timeout=120)
    assert r.returncode == 0, r.stderr.decode()[-2000:]
    out = pickle.loads(r.stdout)
    for name in ("simulate_many", "mc_chunk"):
        assert out[name] is not None, f"{name} ran with 64 threads in 1 MB of address space"
        cls, msg, blob = out[name]
        assert cls is qf.InternalError, (name, cls, msg)
        assert not issubclass(cls, qf.SolverError) and issubclass(cls, RuntimeError)
        # the message says what failed and why (the operating system's reason)
        assert msg.startswith("internal error in "), msg
        assert "thread" in msg and "\n" not in msg, msg
        e = pickle.loads(blob)
        assert type(e) is qf.InternalError and str(e) == msg


def test_internal_error_is_exported_picklable_and_the_class_the_core_raises():
    assert qf.InternalError.__module__ == "qzsfric"
    assert _core.InternalError is qf.InternalError and "InternalError" in qf.__all__
    e = pickle.loads(pickle.dumps(qf.InternalError("internal error in x: y")))
    assert type(e) is qf.InternalError and e.args == ("internal error in x: y",)


def test_core_errors_map_to_their_classes_from_python():
    # QzsError::Bistable -> ValueError (the core's message, unchanged)
    bistable = qf.Isolator(kv=1e3, kh=2e4, a=0.08, L0=0.16)
    with pytest.raises(ValueError, match="bistable geometry"):
        bistable.slip_deflection()
    # QzsError::Integration -> IntegrationError with t and h
    with pytest.raises(qf.IntegrationError) as ei:
        qf.simulate(PAPER, qf.harmonic_base(0.004, 20.0), 1.0, max_steps=3)
    assert ei.value.t == 0.0 and ei.value.h > 0
    # QzsError::InvalidParameter from the core's own check of a noise band
    with pytest.raises(ValueError, match="is invalid: allowed range is"):
        _core.white_noise(_core.NoiseSpec(1e-3, 10.0, 900.0, 1000.0), 16, 0, 0)


def test_results_cross_as_pyclasses_whose_getters_hand_out_the_arrays_built_once():
    tr = qf.simulate(PAPER, qf.harmonic_base(0.004, 20.0), 1.0, log_events=True)
    raw, st, ev = _core.simulate(
        PAPER,
        qf.harmonic_base(0.004, 20.0),
        qf.timedomain._Run(
            1.0,
            None,
            (0.0, 0.0, 0.0),
            qf.timedomain._Ode(1e-8, 1e-12, np.inf, 2_000_000_000, "auto"),
            True,
        ),
    )
    assert isinstance(raw, _core.Trajectory) and isinstance(st, _core.Stats)
    assert raw.t is raw.t  # no copy per access
    assert raw.t.dtype == np.float64 and raw.slipping.dtype == np.bool_
    assert ev.from_mode.dtype == np.int8
    np.testing.assert_array_equal(raw.u, tr.u)
    np.testing.assert_array_equal(ev.t, tr.events["t"])
    assert st.events == st.stick_to_slip + st.slip_to_stick + st.kept == tr.stats["events"]
    assert st.accepted == tr.stats["accepted"] and isinstance(st.accepted, int)


def test_continuation_results_cross_as_pyclasses_read_the_same_as_the_frf():
    """hb_continue, mhb_continue and ratchet_continue hand out typed branches whose columns are
    built once; the FRF is made of exactly these numbers (compared bit for bit) and
    continue_branch still hands the single-harmonic branch out as a dict."""
    from qzsfric.continuation import _continue, continue_branch

    wn, z = PAPER.omega_n, 0.055 * PAPER.a
    window = (0.02 * wn, 0.6 * wn)
    hb = _continue(PAPER, z, window, None)
    assert isinstance(hb, _core.HbBranch) and hb.omega is hb.omega
    assert hb.kink.dtype == np.bool_ and hb.iterations.dtype == np.int64
    f1 = qf.frf(PAPER, z, omega=window)
    np.testing.assert_array_equal(hb.omega, f1.omega)
    np.testing.assert_array_equal(hb.u, f1.U)
    d = continue_branch(PAPER, z, window)
    assert isinstance(d, dict) and d["status"] == hb.status == f1.status
    np.testing.assert_array_equal(d["xs"], hb.xs)
    assert d["stats"] == hb.stats and len(d["special"]) == len(f1.special)

    mhb = _continue(PAPER, z, window, None, (3, False, _core.mhb_default_samples(3), True))
    assert isinstance(mhb, _core.MhbBranch) and mhb.q is mhb.q
    assert mhb.drift_per_cycle is None and mhb.level is None
    # odd harmonics 1, 3: (sin, cos) each
    assert mhb.q.shape == (len(mhb.omega), 4) and mhb.stuck.dtype == np.bool_
    assert mhb.stats["evaluations"] > 0 and mhb.samples > 0

    dead = PAPER.with_deadweight()
    f3 = qf.frf(dead, z, omega=window, harmonics=3, full_harmonics=True)
    r = _continue(dead, z, window, None, (3, True, f3.samples, True), True)
    assert isinstance(r, _core.MhbBranch) and r.drift_per_cycle is r.drift_per_cycle
    assert r.level is not None and len(r.level) == len(r.omega)
    np.testing.assert_array_equal(r.drift_per_cycle, f3.drift_per_cycle)
    np.testing.assert_array_equal(r.q, f3.coefficients)
