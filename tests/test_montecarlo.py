"""Monte Carlo campaigns: linear isolator against the exact spectrum, reproducibility across
executors/chunking/threads (incl. a real Dask LocalCluster), checkpoint/resume after SIGKILL,
Ctrl-C, and the paper's Fig 15 ordering."""

import concurrent.futures as cf
import math
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest
import qzsfric as qf
import scipy.signal as ss
from scipy import integrate

S0 = qf.g2_per_hz(0.1)
PAPER = qf.Isolator.paper()


def _H2(iso, f):
    """|X''/Z''|^2 of the linear isolator (absolute acceleration over base acceleration)."""
    w = 2 * np.pi * f
    return (iso.kv**2 + (iso.c * w) ** 2) / ((iso.kv - iso.m * w**2) ** 2 + (iso.c * w) ** 2)


def test_linear_isolator_psd_and_rms_against_exact_spectrum():
    lin = PAPER.linear()
    runs, dur, fs, nps = 8, 100.0, 5000.0, 4096
    mc = qf.monte_carlo(
        lin, runs, S0, duration=dur, fs=fs, seed=11, nperseg=nps, transient=5.0, progress=False
    )
    f = mc.f
    # Input between samples is the first-order hold of the samples: the continuous input PSD
    # is S0 sinc^4(f/fs) (triangle kernel), and that is what the integrator is driven with.
    expect = S0 * _H2(lin, f) * np.sinc(f / fs) ** 4
    # Welch: K segments per run with 50 % overlap Hann (~0.95 K effective), R runs averaged:
    # each bin ~ chi^2 with 2 * 0.95 K R dof -> relative std 1/sqrt(0.95 K R).
    K = (int((dur - 5.0) * fs) - nps) // (nps // 2) + 1
    sigma = 1 / math.sqrt(0.95 * K * runs)
    # Away from the resonance (where the 1.2 Hz resolution smooths the 0.7 Hz wide peak) and
    # from the band edges.
    sel = ((f > 3) & (f < 15)) | ((f > 35) & (f < 450))
    ratio = mc.psd_mean[sel] / expect[sel]
    # The band mean over these ~350 bins is an estimate of the input's level over the 427 Hz
    # they span and the 8 x 95 s recorded: sigma = 1/sqrt(B T) = 0.17 % (see test_random);
    # measured -0.012 %, asserted 4 sigma = 0.70 %.
    band = 12.0 + 415.0
    sigma_band = 1 / math.sqrt(band * (dur - 5.0) * runs)
    assert abs(ratio.mean() - 1) < 4 * sigma_band, (ratio.mean() - 1, sigma_band)
    assert np.max(np.abs(ratio - 1)) < 5 * sigma
    # RMS: sigma^2 = int_band S0 |H|^2 sinc^4 df, resonance resolved by quad.
    var, _ = integrate.quad(
        lambda x: S0 * _H2(lin, x) * np.sinc(x / fs) ** 4,
        1.0,
        500.0,
        points=[lin.f_n],
        limit=400,
        epsrel=1e-10,
    )
    # the estimate of the variance of a lightly damped response over T = 95 s has relative std
    # ~ 1/sqrt(2 zeta omega_n T) = 6 % per run, 2.1 % over 8 runs: allow 4 sigma (measured
    # -0.30 %).
    assert np.mean(mc.rms**2) == pytest.approx(var, rel=0.085)
    assert mc.status == "complete" and list(mc.runs) == list(range(runs))


def test_bit_for_bit_across_executors_chunking_and_threads(tmp_path):
    kw = dict(duration=3.0, seed=5, progress=False)
    ref = qf.monte_carlo(PAPER, 6, S0, **kw)
    variants = [
        qf.monte_carlo(PAPER, 6, S0, threads=1, chunk_size=1, **kw),
        qf.monte_carlo(PAPER, 6, S0, threads=2, chunk_size=4, **kw),
        # one run at a time, and 2 or 8 runs interleaved per thread (default 4)
        qf.monte_carlo(PAPER, 6, S0, threads=1, lanes=1, **kw),
        qf.monte_carlo(PAPER, 6, S0, threads=2, lanes=2, chunk_size=5, **kw),
        qf.monte_carlo(PAPER, 6, S0, threads=1, lanes=8, **kw),
    ]
    with cf.ThreadPoolExecutor(3) as ex:
        variants.append(qf.monte_carlo(PAPER, 6, S0, executor=ex, chunk_size=2, **kw))
    with cf.ProcessPoolExecutor(2) as ex:
        variants.append(qf.monte_carlo(PAPER, 6, S0, executor=ex, chunk_size=3, **kw))
    for v in variants:
        np.testing.assert_array_equal(v.psd_runs, ref.psd_runs)
        np.testing.assert_array_equal(v.rms, ref.rms)
        np.testing.assert_array_equal(v.slip_fraction, ref.slip_fraction)
        np.testing.assert_array_equal(v.event_rate, ref.event_rate)
        assert v.psd_mean.tobytes() == ref.psd_mean.tobytes()


def test_dask_local_cluster_gives_identical_results():
    distributed = pytest.importorskip("distributed")
    kw = dict(duration=2.0, seed=9, progress=False)
    ref = qf.monte_carlo(PAPER, 4, S0, **kw)
    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        res = qf.monte_carlo(PAPER, 4, S0, executor=client.get_executor(), chunk_size=1, **kw)
    np.testing.assert_array_equal(res.psd_runs, ref.psd_runs)
    np.testing.assert_array_equal(res.rms, ref.rms)


_SCRIPT = textwrap.dedent(
    """
    import sys, qzsfric as qf
    store = sys.argv[1]
    mc = qf.monte_carlo(qf.Isolator.paper(), 10, qf.g2_per_hz(0.1), duration=float(sys.argv[2]),
                        seed=3, store=store, chunk_size=1, threads=1, progress=False)
    print(mc.status, len(mc.runs), flush=True)
    """
)


def test_checkpoint_resume_after_sigkill(tmp_path):
    store = tmp_path / "store"
    script = tmp_path / "run.py"
    script.write_text(_SCRIPT)
    p = subprocess.Popen([sys.executable, str(script), str(store), "20.0"])
    deadline = time.time() + 120
    while time.time() < deadline:
        if store.exists() and len(list(store.glob("chunk_*.npz"))) >= 3:
            break
        time.sleep(0.02)
    p.send_signal(signal.SIGKILL)
    p.wait()
    n_done = len(list(store.glob("chunk_*.npz")))
    assert 3 <= n_done < 10, n_done
    resumed = qf.monte_carlo(
        PAPER, 10, S0, duration=20.0, seed=3, store=store, chunk_size=1, threads=1, progress=False
    )
    fresh = qf.monte_carlo(PAPER, 10, S0, duration=20.0, seed=3, progress=False)
    np.testing.assert_array_equal(resumed.psd_runs, fresh.psd_runs)
    np.testing.assert_array_equal(resumed.rms, fresh.rms)
    assert len(list(store.glob("chunk_*.npz"))) == 10
    # a different campaign refuses the same store
    with pytest.raises(ValueError, match="different settings"):
        qf.monte_carlo(PAPER, 10, S0, duration=20.0, seed=4, store=store, progress=False)


def test_ctrl_c_stops_promptly_and_reports_what_finished(tmp_path):
    script = tmp_path / "run.py"
    script.write_text(
        textwrap.dedent(
            """
        import signal
        signal.signal(signal.SIGINT, signal.default_int_handler)  # even if launched ignoring it
        import qzsfric as qf, time, warnings
        warnings.simplefilter("ignore")
        print("start", flush=True)
        t = time.time()
        mc = qf.monte_carlo(qf.Isolator.paper(), 400, qf.g2_per_hz(0.1), duration=100.0,
                            seed=1, chunk_size=2, progress=False)
        print(mc.status, len(mc.runs), round(time.time() - t, 2), flush=True)
        """
        )
    )
    p = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, text=True)
    assert p.stdout.readline().strip() == "start"
    time.sleep(1.5)
    t_int = time.time()
    p.send_signal(signal.SIGINT)
    out, _ = p.communicate(timeout=60)
    elapsed = time.time() - t_int
    status, n, _ = out.split()
    assert status == "interrupted" and 0 <= int(n) < 400
    assert elapsed < 5.0  # prompt: the Rust runs poll the cancel flag every ~13 s simulated


def test_fig15_ordering_friction_10N_lowest_qzs_lowers_resonance():
    kw = dict(duration=30.0, seed=0, progress=False, transient=2.0)
    res = {
        name: qf.monte_carlo(iso, 4, S0, **kw)
        for name, iso in [
            ("linear", PAPER.linear()),
            ("qzs", PAPER.without_friction()),
            ("fric10", PAPER),
            ("fric50", PAPER.replace(slip_force=50.0)),
        ]
    }
    peak = {k: r.f[1:][np.argmax(r.psd_mean[1:])] for k, r in res.items()}
    rms = {k: r.rms_mean for k, r in res.items()}
    assert peak["qzs"] < 0.5 * peak["linear"]  # QZS lowers the resonance (22.5 Hz linear)
    assert abs(peak["linear"] - PAPER.f_n) < 1.5
    assert rms["fric10"] < rms["fric50"] < rms["qzs"] < rms["linear"]
    # the spreads over seeds are far smaller than the gaps
    for a, b in [("fric10", "fric50"), ("fric50", "qzs")]:
        assert rms[b] - rms[a] > 3 * (res[a].rms_std + res[b].rms_std)


@pytest.mark.parametrize(
    "kwargs,fragment",
    [
        (dict(n_runs=0), "n_runs = 0"),
        (dict(duration=-1.0), "duration = -1.0"),
        (dict(fs=600.0), "fs = 600.0"),
        (dict(nperseg=10**9), "nperseg"),
        (dict(transient=200.0), "transient = 200.0"),
        (dict(seed=-3), "seed = -3"),
        (dict(lanes=3), "lanes = 3"),
    ],
)
def test_bad_inputs(kwargs, fragment):
    args = dict(n_runs=2, S0=S0, duration=100.0)
    args.update(kwargs)
    n = args.pop("n_runs")
    with pytest.raises(ValueError, match=fragment):
        qf.monte_carlo(PAPER, n, progress=False, **args)


def _campaign_and_single_runs(transient):
    """A small campaign, and each of its runs re-done alone with qf.simulate on the same record
    (qf.white_noise(seed, run=i)), up to its last sample (duration - 1/fs)."""
    dur, fs, nps = 4.0, 5000.0, 2048
    mc = qf.monte_carlo(
        PAPER,
        3,
        S0,
        duration=dur,
        fs=fs,
        seed=7,
        transient=transient,
        nperseg=nps,
        progress=False,
    )
    runs = []
    for i in range(3):
        e = qf.white_noise(S0, (1.0, 500.0), dur, fs, seed=7, run=i)
        t_end = (e.acc.size - 1) / fs
        tr = qf.simulate(PAPER, e, t_end, log_events=True)
        runs.append((tr, t_end))
    return mc, runs, fs, nps


def test_every_per_run_field_against_single_runs_and_scipy_welch():
    """rms, mean_acc, rms_u, max_abs_u, slip_fraction, accepted_steps, psd_runs, psd_mean,
    psd_std, rms_mean, rms_std, f of a campaign (transient 1 s) against the same records run
    alone (qf.simulate, itself checked against a separate integrator in test_differential) with
    statistics over the samples after the transient and scipy.signal.welch."""
    transient = 1.0
    mc, runs, fs, nps = _campaign_and_single_runs(transient)
    psds = []
    for i, (tr, _) in enumerate(runs):
        k = tr.t >= transient - 1e-12
        a = tr.acc[k]
        # measured <= 2e-14 relative (the same integration, summed in another order)
        assert mc.rms[i] == pytest.approx(np.sqrt(np.mean(a**2)), rel=1e-12)
        assert mc.mean_acc[i] == pytest.approx(np.mean(a), rel=1e-10)
        assert mc.rms_u[i] == pytest.approx(np.sqrt(np.mean(tr.u[k] ** 2)), rel=1e-12)
        assert mc.max_abs_u[i] == pytest.approx(np.abs(tr.u[k]).max(), rel=1e-12)
        assert mc.slip_fraction[i] == pytest.approx(tr.slipping[k].mean(), rel=1e-12)
        assert mc.slip_fraction[i] > 0.2
        assert mc.accepted_steps[i] == tr.stats["accepted"]
        f, S = ss.welch(a, fs, "hann", nps, nps // 2)
        np.testing.assert_array_equal(mc.f, f)
        # measured 1.7e-10 relative (largest where the spectrum is smallest, above the band)
        np.testing.assert_allclose(mc.psd_runs[i], S, rtol=1e-8)
        psds.append(S)
    psds = np.array(psds)
    np.testing.assert_allclose(mc.psd_mean, psds.mean(axis=0), rtol=1e-8)
    np.testing.assert_allclose(mc.psd_std, psds.std(axis=0, ddof=1), rtol=1e-6)
    assert mc.rms_mean == pytest.approx(mc.rms.mean(), rel=1e-15)
    assert mc.rms_std == pytest.approx(np.std(mc.rms, ddof=1), rel=1e-12)
    df = mc.to_dataframe()
    assert len(df) == 3


def _switches_after(tr, t0):
    ev = tr.events
    return int(np.count_nonzero((ev["from_mode"] != ev["to_mode"]) & (ev["t"] >= t0)))


def test_event_rate_without_transient_is_switches_per_second():
    mc, runs, _, _ = _campaign_and_single_runs(0.0)
    for i, (tr, t_end) in enumerate(runs):
        n = _switches_after(tr, 0.0)
        assert n > 50
        # divided by the nominal duration 4 s (the run ends at its last sample, 4 s - 1/fs:
        # 5e-5 relative); a 1 % error fails
        assert mc.event_rate[i] == pytest.approx(n / t_end, rel=1e-4)


def test_event_rate_with_a_transient_counts_the_switches_after_it():
    """Like every other per-run statistic, the rate is taken after the transient: the switches
    in [transient, t_end] per second of that window.

    Fails on the library as of this test: monte_carlo divides the switches of the WHOLE run
    (transient included: 90, 87, ... here) by duration - transient (3 s), so the rate is
    overstated (30.0/s against 25.3/s for run 0, +18 %); with transient = 0 it is right."""
    transient = 1.0
    mc, runs, _, _ = _campaign_and_single_runs(transient)
    for i, (tr, t_end) in enumerate(runs):
        n = _switches_after(tr, transient)
        assert mc.event_rate[i] == pytest.approx(n / (t_end - transient), rel=1e-4), (
            mc.event_rate[i] * (t_end - transient),
            n,
            _switches_after(tr, 0.0),
        )
