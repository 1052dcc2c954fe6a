"""The deadweight section of ``qzsfric reproduce`` (quick mode): its CSVs, the stepped-sine drift
against the steady-ratchet harmonic balance, and the sink rate against a direct Monte Carlo call.
"""

import matplotlib
import numpy as np
import pytest
import qzsfric as qf
from _exact_csv import read_csv
from qzsfric import _reproduce_deadweight as dw
from qzsfric import reproduce as rp
from qzsfric.timedomain import paper_omegas

matplotlib.use("Agg")


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("deadweight")
    R = rp._Run(out, quick=True, progress=False, total=1)
    dw.deadweight_section(R, rp.PAPER, quick=True)
    return R, out


def test_csv_columns_and_summary_rows(quick_run):
    R, out = quick_run
    expected = {
        "deadweight_drift": ["Omega", "drift_per_cycle_m", "stable", "stuck"],
        "deadweight_sweep_drift": [
            "sweep_direction",
            "sweep_omega_rad_s",
            "sweep_Omega",
            "sweep_T_abs_first_harmonic",
            "sweep_slipped",
            "sweep_drift_per_cycle_m",
            "hb_drift_per_cycle_m",
            "relative_difference",
        ],
        "deadweight_boundary": ["Omega", "Zhat_ratchet_free"],
        "deadweight_slip_force": ["Omega", "smallest_safe_slip_force_N"],
        "deadweight_sink_rate": [
            "run",
            "static_load_N",
            "drift_m",
            "sink_rate_m_s",
            "no_load_drift_m",
            "no_load_sink_rate_m_s",
        ],
    }
    for stem, cols in expected.items():
        df = read_csv(out / f"{stem}.csv")
        assert len(df) > 0, stem
        for c in cols:
            assert c in df.columns, (stem, c)
    sink = read_csv(out / "deadweight_sink_rate.csv")
    # the slider position at the four wander times, with and without the static load
    assert sum(c.startswith("w_m@t=") for c in sink.columns) == 4
    assert sum(c.startswith("no_load_w_m@t=") for c in sink.columns) == 4
    assert (out / "deadweight.png").stat().st_size > 0
    quantities = " | ".join(r["quantity"] for r in R.rows)
    for needle in [
        "sink per cycle at Zhat = 0.055",
        "drift per cycle along the Fig 5 sweep",
        "ratchet-free base amplitude",
        "sink rate under the Fig 14 noise",
        "smallest slip force",
    ]:
        assert needle in quantities, needle


def test_sweep_drift_agrees_with_harmonic_balance(quick_run):
    """The quick run's stepped sine (0.5 rad/s steps, 10 + 5 cycles) against the section's
    harmonic-balance column, the seven-harmonic steady ratchet solved at each step's frequency.

    The column's solver is checked first against a ratchet branch continued here over the
    window (single-valued and stable, checked): started at ten of the branch's own frequencies
    it returns the continued points (measured 4e-15 relative, 2e-14 Z absolute at the point
    just past the slip onset where the drift is 1e-11 m), asserted to 1e-12 of the drift or
    1e-12 Z. The sweep then agrees with the column to median 6.5e-5 and max 6.3e-3 relative
    (measured, the max at the first step after the slip onset, Omega ~ 0.032, where the 10
    settle cycles matter most). Tolerances: median 3e-4, max 2e-2 (4.6x and 3.2x margin); the
    contact state (stuck or slipping) must agree at every step. A linear interpolation of the
    continued branch would be off by up to 5e-2 at that step.
    """
    R, out = quick_run
    df = read_csv(out / "deadweight_sweep_drift.csv")
    iso = qf.Isolator.paper().with_deadweight()
    wn = iso.omega_n
    Z = dw.ZHAT_FIG5 * iso.a
    # the section's sweep: the Fig 5 protocol at the quick run's step
    np.testing.assert_allclose(df["sweep_omega_rad_s"], paper_omegas(3.0, 50.0, R.sweep_step))
    r = qf.frf(
        iso,
        Z,
        omega=(dw.WINDOW[0] * wn, dw.WINDOW[1] * wn),
        harmonics=7,
        full_harmonics=True,
        warn=False,
    )
    assert np.all(np.diff(r.Omega) > 0) and r.stable.all()
    k = np.flatnonzero(r.in_window & (r.drift_per_cycle != 0))
    k = k[:: max(1, len(k) // 9)]
    assert len(k) >= 9
    np.testing.assert_allclose(
        dw.hb_drift_at(iso, Z, r.omega[k], 7), r.drift_per_cycle[k], rtol=1e-12, atol=1e-12 * Z
    )
    hb = df["hb_drift_per_cycle_m"].to_numpy()
    sw = df["sweep_drift_per_cycle_m"].to_numpy()
    assert np.array_equal(sw == 0, hb == 0)
    both = sw != 0
    assert both.sum() > 0.9 * len(sw)  # the branch ratchets over most of the sweep
    rel = np.abs(sw[both] / hb[both] - 1)
    assert np.median(rel) < 3e-4, np.median(rel)
    assert rel.max() < 2e-2, rel.max()
    np.testing.assert_allclose(df["relative_difference"][both], rel, rtol=1e-12)
    # the column is that solver's (a few rows recomputed)
    rows = np.flatnonzero(both)[::40]
    om = df["sweep_omega_rad_s"].to_numpy()[rows]
    np.testing.assert_allclose(hb[rows], dw.hb_drift_at(iso, Z, om, 7), rtol=1e-12)


def test_sink_rate_equals_direct_monte_carlo(quick_run):
    """The CSV is the Fig 14-15 campaign's noise (0.1 g^2/Hz, 1-500 Hz, 5 kHz, seed 1, 2 s
    transient) with the quick run's runs and duration: a direct call must give the same numbers
    (bit for bit in the integrator; 1e-12 relative allows for the CSV's decimal round trip)."""
    R, out = quick_run
    assert (R.n_runs, R.duration) == (4, 20.0)
    df = read_csv(out / "deadweight_sink_rate.csv")
    iso = qf.Isolator.paper().with_deadweight()
    kw = dict(duration=20.0, seed=1, transient=2.0, nperseg=4096, progress=False)
    mc = qf.monte_carlo(iso, 4, qf.g2_per_hz(0.1), **kw)
    np.testing.assert_allclose(df["sink_rate_m_s"], mc.sink_rate, rtol=1e-12)
    np.testing.assert_allclose(df["drift_m"], mc.drift, rtol=1e-12)
    assert np.all(mc.sink_rate < 0)  # the weight-carrying contact sinks under this noise
    mc0 = qf.monte_carlo(iso.replace(static_load=0.0), 4, qf.g2_per_hz(0.1), **kw)
    np.testing.assert_allclose(df["no_load_sink_rate_m_s"], mc0.sink_rate, rtol=1e-12)
    w_cols = [c for c in df.columns if c.startswith("w_m@t=")]
    np.testing.assert_allclose(df[w_cols].to_numpy(), mc.wander, rtol=1e-12)


def test_sweep_drift_solver_converges_on_the_full_resolution_grid():
    """The full run (the README's main command) solves the ratchet at each of the 471
    distinct frequencies of the paper's 0.1 rad/s sweep grid; one of them (12.3 rad/s) needs
    the start from fewer harmonic orders. Against the stepped sine on that grid (time
    integration, 10 + 5 cycles per step): stuck or slipping alike at all 941 steps; the
    relative difference of the drift per cycle, measured median 6.5e-5 and max 1.7e-2 (at
    Omega 0.033, where the drift is 0.1 mm per cycle and the 10 settling cycles leave the
    most transient), bounds 3e-4 / 3e-2."""
    iso = qf.Isolator.paper().with_deadweight()
    Z = dw.ZHAT_FIG5 * iso.a
    oms = paper_omegas(3.0, 50.0, 0.1)
    assert len(oms) == 941 and len(np.unique(oms)) == 471
    sw = qf.stepped_sine(iso, Z, oms)
    d = dw.hb_drift_at(iso, Z, sw.omega, 7)
    assert np.all(np.isfinite(d))
    assert np.array_equal(d == 0, sw.drift_per_cycle == 0)
    both = d != 0
    assert both.sum() > 0.9 * len(d)
    rel = np.abs(sw.drift_per_cycle[both] / d[both] - 1)
    assert np.median(rel) < 3e-4, np.median(rel)
    assert rel.max() < 3e-2, rel.max()


@pytest.mark.parametrize("Om", [0.02, 0.172, 0.4])
def test_smallest_safe_slip_force_is_the_boundary(Om):
    """The summary's smallest safe slip force: at it the ratchet-free amplitude (itself checked
    against a multi-harmonic balance of the stuck oscillator) reaches Zhat = 0.065, and 1e-7
    below it (100 times the root's tolerance of 1e-9 of the static load) it does not."""
    iso = qf.Isolator.paper().with_deadweight()
    om = Om * iso.omega_n
    z_max = dw.ZHAT_RANGE[1] * iso.a
    sf = dw.smallest_safe_slip_force(iso, om, z_max)
    assert iso.static_load < sf < np.inf
    amp = qf.ratchet_free_amplitude
    assert float(amp(iso.replace(slip_force=sf), om)) >= z_max
    assert float(amp(iso.replace(slip_force=sf - 1e-7 * iso.static_load), om)) < z_max
