"""What a new user meets in the first hour: outputs and errors that explain themselves.

CLI runs go through a subprocess, as a user runs them; the library checks compare with
independent computations (scipy integration, closed forms) where numbers are involved.
"""

import concurrent.futures as cf
import fcntl
import json
import math
import os
import pickle
import pty
import struct
import subprocess
import sys
import termios
import warnings

import numpy as np
import pytest
import qzsfric as qf
from _exact_csv import read_csv
from qzsfric.cli import _load_config, build_parser

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

PAPER = qf.Isolator.paper()
S0 = qf.g2_per_hz(0.1)
COMMANDS = ["reproduce", "frf", "sweep", "random", "element"]


def _run(*args, timeout=300):
    return subprocess.run(
        [sys.executable, "-m", "qzsfric.cli", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def _one_line_error(r, code=2):
    assert r.returncode == code, (r.returncode, r.stderr)
    assert "Traceback" not in r.stderr and 'File "' not in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1, r.stderr
    return r.stderr.strip()


# -- 1. --out is checked before any computation ------------------------------------------------
# A campaign this size runs for hours; the subprocess timeout (60 s) fails the test if the
# command started computing before looking at --out.
_HUGE_RANDOM = ["--runs", "5000", "--duration", "1000"]


def test_out_that_is_a_file_fails_first_in_one_line(tmp_path):
    f = tmp_path / "results.txt"
    f.write_text("not a directory\n")
    r = _run("random", "--out", str(f), *_HUGE_RANDOM, timeout=60)
    msg = _one_line_error(r)
    assert f"--out {str(f)!r} is invalid: it is an existing file" in msg
    assert f.read_text() == "not a directory\n"


def test_out_that_cannot_be_created_fails_first_in_one_line(tmp_path):
    f = tmp_path / "a-file"
    f.write_text("")
    bad = f / "sub" / "dir"  # below a regular file: cannot be created
    for cmd, extra in (("random", _HUGE_RANDOM), ("sweep", ["--step", "1e-4"])):
        r = _run(cmd, "--out", str(bad), *extra, timeout=60)
        msg = _one_line_error(r)
        assert "cannot create the directory" in msg and str(bad) in msg


def test_out_is_created_when_missing(tmp_path):
    out = tmp_path / "new" / "nested"
    r = _run("element", "--out", str(out), "--grid", "20", "--points", "41")
    assert r.returncode == 0, r.stderr
    assert (out / "fourier_coefficients.csv").exists()


# -- 2. figures --------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def reproduced(tmp_path_factory):
    """One in-process quick reproduction; the figures are kept open for inspection."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from qzsfric import reproduce as rp

    figs = {}
    orig_save = rp._Run.save
    orig_close = plt.close

    def save(self, fig, stem, params):
        figs[stem] = fig
        plt.close = lambda *a, **k: None  # keep it for the test
        try:
            orig_save(self, fig, stem, params)
        finally:
            plt.close = orig_close

    out = tmp_path_factory.mktemp("repro")
    rp._Run.save = save
    try:
        res = rp.reproduce(out, quick=True, progress=False)
    finally:
        rp._Run.save = orig_save
    yield out, figs, res
    for f in figs.values():
        orig_close(f)


def _legend_texts(ax):
    leg = ax.get_legend()
    return [t.get_text() for t in leg.get_texts()] if leg else []


def test_fig5_legend_names_unstable_branch_and_stick_slip_with_distinct_markers(reproduced):
    _, figs, _ = reproduced
    ax = figs["fig05b_hbm_vs_time_integration"].axes[0]
    texts = _legend_texts(ax)
    assert any("unstable" in t for t in texts), texts
    assert any("stick-slip" in t for t in texts), texts
    leg = ax.get_legend()
    markers = {
        t.get_text(): h.get_marker()
        for t, h in zip(leg.get_texts(), leg.legend_handles, strict=True)
        if hasattr(h, "get_marker")
    }
    up = next(m for t, m in markers.items() if "increasing" in t)
    unstable = next(m for t, m in markers.items() if "unstable" in t)
    assert up != unstable  # the sweep-up marks no longer look like the unstable circles


def test_fig7_title_inside_the_figure(reproduced):
    _, figs, _ = reproduced
    fig = figs["fig07_hysteresis_loop"]
    fig.canvas.draw()
    r = fig.canvas.get_renderer()
    title = fig.axes[0].title.get_window_extent(r)
    box = fig.bbox
    assert title.x0 >= box.x0 - 0.5 and title.x1 <= box.x1 + 0.5, (title, box)


def test_fig9_legend_does_not_cover_the_curves(reproduced):
    _, figs, _ = reproduced
    for stem in ("fig09a_friction_vs_qzs_vs_linear", "fig09b_friction_vs_qzs_vs_linear"):
        fig = figs[stem]
        fig.canvas.draw()
        r = fig.canvas.get_renderer()
        ax = fig.axes[0]
        leg = ax.get_legend().get_window_extent(r)
        axb = ax.get_window_extent(r)
        assert leg.x0 >= axb.x1, stem  # entirely right of the plotting area
        assert leg.x1 <= fig.bbox.x1 + 0.5, stem  # and not clipped


def test_psd_and_rms_in_one_unit_convention(reproduced):
    out, figs, res = reproduced
    a1, a2 = figs["fig14_random_base_acceleration"].axes
    assert a1.get_ylabel() == "base acceleration [m/s^2]"
    assert a2.get_ylabel() == "acceleration PSD [(m/s^2)^2/Hz]"
    ax15 = figs["fig15_response_psd"].axes[0]
    assert ax15.get_ylabel() == "acceleration PSD [(m/s^2)^2/Hz]"
    assert all("m/s^2" in t and " g" not in t for t in _legend_texts(ax15))
    df = read_csv(out / "fig14_random_base_acceleration.csv")
    assert {"psd_m2_s-4_per_Hz", "acc_m_s2"} <= set(df.columns)
    # the S0 line sits at S0 in (m/s^2)^2/Hz, and the in-band Welch level is S0 within 3 %
    # (one 20 s record, 4096-sample segments: 47 averages x ~400 bins; measured 1 %)
    f, S = df["f_Hz"].to_numpy(), df["psd_m2_s-4_per_Hz"].to_numpy()
    inband = (f > 2) & (f < 498)
    assert np.mean(S[inband]) == pytest.approx(S0, rel=0.03)
    level_row = next(r for r in res["rows"] if "input PSD level" in r["quantity"])
    assert "(m/s^2)^2/Hz" in level_row["qzsfric"]


# -- 4. summary wording ---------------------------------------------------------------------------
def test_summary_says_window_edge_where_a_maximum_is_not_a_peak(reproduced):
    out, _, res = reproduced
    row = next(r for r in res["rows"] if "resonance peak decreases" in r["quantity"])
    # the frictionless QZS branch climbs to the window end: its maximum is T_abs there
    r = qf.frf(
        PAPER.replace(zeta=0.001, slip_force=math.inf),
        0.045 * PAPER.a,
        omega=(0.02 * PAPER.omega_n, 0.4 * PAPER.omega_n),
        warn=False,
    )
    assert r.peak("abs") is None
    edge = float(np.max(r.T_abs[r.in_window]))
    assert f"inf N: {edge:.2f} (no peak: largest value, at the window edge)" in row["qzsfric"]
    assert "ERRATA" not in (out / "summary.md").read_text()


# -- 3. CLI CSVs and progress -------------------------------------------------------------------
def test_frf_csv_has_units_and_real_floquet_columns(tmp_path):
    r = _run("frf", "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr
    df = read_csv(tmp_path / "frf.csv")
    for col in ("omega_rad_s", "Omega", "U_m", "T_abs", "floquet1_re_1_per_s"):
        assert col in df.columns, df.columns
    assert all(df[c].dtype.kind in "fbi" for c in df.columns), df.dtypes  # one number per cell
    ref = qf.frf(PAPER, 0.055 * PAPER.a, omega=(0.02 * PAPER.omega_n, 0.4 * PAPER.omega_n))
    fl = ref.to_dataframe()["floquet1"].to_numpy()
    np.testing.assert_allclose(df["floquet1_re_1_per_s"], fl.real, rtol=1e-15, atol=0)
    np.testing.assert_allclose(df["floquet1_im_1_per_s"], fl.imag, rtol=1e-15, atol=0)
    np.testing.assert_allclose(df["Omega"], df["omega_rad_s"] / PAPER.omega_n, rtol=1e-15)


def test_sweep_csv_is_self_describing_and_message_counts_steps(tmp_path):
    short = ["--w-min", "20", "--w-max", "30", "--step", "2"]
    short += ["--settle-cycles", "2", "--record-cycles", "2"]
    r = _run("sweep", "--out", str(tmp_path), *short)
    assert r.returncode == 0, r.stderr
    df = read_csv(tmp_path / "sweep.csv")
    oms = qf.paper_omegas(20.0, 30.0, 2.0)
    assert list(df["direction"]) == ["up"] * 6 + ["down"] * 5
    np.testing.assert_array_equal(df["omega_rad_s"], oms)
    np.testing.assert_allclose(df["Omega"], oms / PAPER.omega_n, rtol=1e-15)
    assert {"X_max_m", "T_abs_first_harmonic", "x_mean_m", "slipped"} <= set(df.columns)
    n_slip = int(df["slipped"].sum())
    assert f"the contact slipped in {n_slip} of them" in r.stdout
    assert "slipped at" not in r.stdout
    assert r.stderr == ""  # not a terminal: no progress bar


def _run_on_tty(*args):
    """Runs the CLI with stderr on a pseudo-terminal; returns (returncode, stderr text)."""
    master, slave = pty.openpty()
    # a terminal 100 columns wide (a fresh pty has size 0 x 0, where tqdm draws nothing)
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))
    p = subprocess.Popen(
        [sys.executable, "-m", "qzsfric.cli", *args],
        stdout=subprocess.DEVNULL,
        stderr=slave,
        stdin=subprocess.DEVNULL,
    )
    os.close(slave)
    chunks = []
    while True:
        try:
            b = os.read(master, 4096)
        except OSError:
            break
        if not b:
            break
        chunks.append(b)
    p.wait(timeout=300)
    os.close(master)
    return p.returncode, b"".join(chunks).decode(errors="replace")


def test_progress_bars_on_a_terminal_and_quiet(tmp_path):
    rn = ["--runs", "2", "--duration", "4", "--nperseg", "1024"]
    rc, err = _run_on_tty("random", "--out", str(tmp_path / "r"), *rn)
    assert rc == 0 and "monte_carlo" in err and "run" in err, err
    rc, err = _run_on_tty("random", "--out", str(tmp_path / "q"), *rn, "--quiet")
    assert rc == 0 and err.strip() == "", err
    sw = ["--w-min", "20", "--w-max", "24", "--step", "2", "--settle-cycles", "1"]
    rc, err = _run_on_tty("sweep", "--out", str(tmp_path / "s"), *sw)
    assert rc == 0 and "frequency steps" in err and "elapsed" in err, err


# -- 5. conflicting options, Omega passed as omega, bistable, no source lines ---------------------
@pytest.mark.parametrize(
    "args",
    [
        ["frf", "--Z", "0.004", "--Zhat", "0.05"],
        ["frf", "--omega-min", "3", "--Omega-min", "0.02"],
        ["random", "--S0", "9.6", "--S0-g2", "0.1"],
    ],
)
def test_conflicting_options_are_refused(tmp_path, args):
    r = _run(*args, "--out", str(tmp_path))
    msg = _one_line_error(r)
    assert "conflict" in msg and "give only one" in msg


def test_conflict_between_command_line_and_config(tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text("[excitation]\nZhat = 0.05\n")
    r = _run("frf", "--config", str(cfg), "--Z", "0.004", "--out", str(tmp_path / "o"))
    assert "--Z = 0.004 and --Zhat = 0.05 conflict" in _one_line_error(r)


def test_frf_warns_when_omega_looks_like_normalised_Omega():
    with pytest.warns(qf.FRFWarning, match=r"omega window ends at 0.4 rad/s"):
        qf.frf(PAPER, 0.004, omega=(0.02, 0.4))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        # the paper's own lowest windows start at 0.02 omega_n: far above the threshold
        qf.frf(PAPER, 0.004, omega=(0.02 * PAPER.omega_n, 0.4 * PAPER.omega_n))
        qf.frf(PAPER, 0.004, omega=(0.01 * PAPER.omega_n, 0.05 * PAPER.omega_n))


def test_cli_warning_is_one_line_without_source(tmp_path):
    r = _run("frf", "--out", str(tmp_path), "--omega-min", "0.02", "--omega-max", "0.4")
    assert r.returncode == 0
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("qzsfric: warning: frf: omega window"), lines


def test_bistable_with_friction_raises_once_without_warning(tmp_path):
    iso = PAPER.replace(L0=0.2)
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        with pytest.raises(ValueError, match="bistable geometry"):
            qf.frf(iso, 0.004, (5.0, 50.0))
    assert w == []
    r = _run("frf", "--L0", "0.2", "--out", str(tmp_path))
    assert "bistable geometry" in _one_line_error(r)


# -- 6. base motion -----------------------------------------------------------------------------
def test_white_noise_record_simulates_to_its_duration_and_u_is_untouched():
    exc = qf.white_noise(S0, (1.0, 500.0), duration=4.0, fs=5000.0, seed=2)
    tr = qf.simulate(PAPER, exc, t_end=4.0)
    assert tr.t[-1] == 4.0
    # the same samples as a plain sampled base over the common range: u, force and acc
    # bit-identical (only x = u + z uses the band-limited z)
    plain = qf.simulate(PAPER, qf.sampled_base(exc.acc, exc.fs), t_end=(exc.acc.size - 1) / 5e3)
    n = plain.t.size
    for name in ("t", "u", "v", "w", "force", "acc"):
        np.testing.assert_array_equal(getattr(tr, name)[:n], getattr(plain, name), name)
    # the record is the prefix of a longer one, whose next sample closes the last interval
    longer = qf.white_noise(S0, (1.0, 500.0), duration=5.0, fs=5000.0, seed=2)
    np.testing.assert_array_equal(longer.acc[: exc.acc.size], exc.acc)
    assert exc.next_sample == longer.acc[exc.acc.size]
    # simulate_many gives the same x as simulate
    (many,) = qf.simulate_many(PAPER, [exc], t_end=4.0)
    np.testing.assert_array_equal(many.x, tr.x)


def test_band_limited_base_motion_is_consistent_and_does_not_drift():
    exc = qf.white_noise(S0, (1.0, 500.0), duration=100.0, fs=5000.0, seed=0)
    z, v = exc.base_motion()
    h = 1.0 / exc.fs
    a = exc._samples()
    mid = slice(10_000, -10_000)  # away from the record's ends (taken as one period)
    # z'' = acc and z' = v by 4th-order central differences, independent of the FFT: their
    # truncation error (w h)^4 / 90 is 1.7e-3 at 500 Hz; measured relative RMS 6e-4 and 8e-5
    zpp = (-z[4:] + 16 * z[3:-1] - 30 * z[2:-2] + 16 * z[1:-3] - z[:-4]) / (12 * h * h)
    zp = (-z[4:] + 8 * z[3:-1] - 8 * z[1:-3] + z[:-4]) / (12 * h)
    rel = np.sqrt(np.mean((zpp - a[2:-2])[mid] ** 2)) / np.std(a)
    assert rel < 2e-3, rel
    relv = np.sqrt(np.mean((zp - v[2:-2])[mid] ** 2)) / np.std(v)
    assert relv < 2e-3, relv
    # stationary, with the closed-form displacement variance of white noise S0 in the band:
    # sigma_z^2 = S0 / (3 (2 pi)^4) (f_lo^-3 - f_hi^-3). The ~1 Hz components dominate, so a
    # 100 s record has few independent cycles: measured ratio 1.04 (seeds 0-3: 0.93-1.04); 30 %
    sz = math.sqrt(S0 / (3 * (2 * math.pi) ** 4) * (1.0 - 500.0**-3))
    assert np.std(z) == pytest.approx(sz, rel=0.3)
    halves = np.array_split(z, 2)
    assert abs(np.mean(halves[0]) - np.mean(halves[1])) < sz  # no ramp
    # the paper's 100 s run: x stays within max|z| + max|u| (0.16 + 0.40 m; measured max|x|
    # 0.45 m, where the double integral of the samples from a base at rest drifted to 15.7 m)
    tr = qf.simulate(PAPER, exc, t_end=100.0)
    np.testing.assert_allclose(tr.x, tr.u + exc.displacement(tr.t), rtol=0, atol=1e-15)
    assert np.max(np.abs(tr.x)) <= np.max(np.abs(z)) + np.max(np.abs(tr.u))
    assert np.max(np.abs(z)) < 0.2 and np.max(np.abs(tr.u)) < 0.5


def test_displacement_between_samples_is_smooth():
    exc = qf.white_noise(S0, (1.0, 500.0), duration=2.0, fs=5000.0, seed=1)
    z, v = exc.base_motion()
    t = np.arange(z.size) / exc.fs
    np.testing.assert_array_equal(exc.displacement(t), z)  # on the samples: the samples
    # between samples: cubic Hermite against the spectral (exact band-limited) interpolant at
    # half samples; Hermite error (w h)^4 / 384 relative at 500 Hz, where z is 1e-10 of its
    # low-frequency size: measured 1e-7 of std(z)
    n = z.size
    Z = np.fft.rfft(z)
    f = np.fft.rfftfreq(n, 1 / exc.fs)
    zh = np.fft.irfft(Z * np.exp(1j * 2 * np.pi * f * 0.5 / exc.fs), n)
    err = exc.displacement(t[:-1] + 0.5 / exc.fs) - zh[:-1]
    assert np.max(np.abs(err[100:-100])) < 1e-5 * np.std(z)


# -- 7. typed errors: module, pickling through workers, messages ---------------------------------
def _failing_frf():
    iso = qf.Isolator(m=23.2, kv=1.5, kh=2.5e5, a=1e-12, L0=0.5, slip_force=math.inf)
    return qf.frf(iso, 1e-3, (1e-4, 1e4), warn=False)


def _failing_simulate():
    return qf.simulate(PAPER, qf.harmonic_base(0.004, 20.0), t_end=1.0, max_steps=3)


def test_errors_live_in_qzsfric_and_pickle_with_their_attributes():
    for cls in (qf.SolverError, qf.ConvergenceError, qf.IntegrationError, qf.InternalError):
        assert cls.__module__ == "qzsfric" and getattr(qf, cls.__name__) is cls
        assert getattr(qf._core, cls.__name__) is cls  # the core raises these very classes
    with pytest.raises(qf.ConvergenceError) as ei:
        _failing_frf()
    e = pickle.loads(pickle.dumps(ei.value))
    assert type(e) is qf.ConvergenceError and str(e) == str(ei.value)
    assert (e.omega, e.iterations, e.residual) == (
        ei.value.omega,
        ei.value.iterations,
        ei.value.residual,
    )
    assert e.omega == pytest.approx(1e-4)
    with pytest.raises(qf.IntegrationError) as ei:
        _failing_simulate()
    e = pickle.loads(pickle.dumps(ei.value))
    assert type(e) is qf.IntegrationError and (e.t, e.h) == (ei.value.t, ei.value.h)


def test_solver_failure_in_a_process_pool_worker_comes_back_as_itself():
    with cf.ProcessPoolExecutor(1) as ex:
        with pytest.raises(qf.ConvergenceError) as ei:
            ex.submit(_failing_frf).result()
        assert ei.value.omega == pytest.approx(1e-4) and ei.value.iterations is not None
        with pytest.raises(qf.IntegrationError) as ei:
            ex.submit(_failing_simulate).result()
        assert ei.value.t == 0.0 and ei.value.h > 0


def test_solver_failure_in_a_dask_worker_comes_back_as_itself():
    distributed = pytest.importorskip("distributed")
    with (
        distributed.LocalCluster(
            n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        with pytest.raises(qf.ConvergenceError) as ei:
            client.submit(_failing_frf, pure=False).result()
        assert ei.value.omega == pytest.approx(1e-4)
        with pytest.raises(qf.IntegrationError) as ei:
            client.submit(_failing_simulate, pure=False).result()
        assert ei.value.t == 0.0


def test_messages_name_omega_and_print_numbers_short():
    with pytest.raises(ValueError) as ei:
        qf.frf(PAPER, 0.004, (50.0, 10.0))
    assert str(ei.value).startswith("omega = (50.0, 10.0) is invalid")
    assert "w_max" not in str(ei.value)
    with pytest.raises(qf.SolverError) as ei:
        qf.frf(PAPER, 1e-300, (1e-200, 50.0), warn=False)
    assert "omega = 1e-200 rad/s" in str(ei.value) and "00000000" not in str(ei.value)
    from qzsfric._errors import fmt

    assert [fmt(x) for x in (1e-200, 0.25, 50.0, 3, 1.5e20)] == [
        "1e-200",
        "0.25",
        "50.0",
        "3",
        "1.5e+20",
    ]


def _campaign(store=None):
    return qf.monte_carlo(
        PAPER, 4, S0, duration=1.0, seed=11, store=store, chunk_size=1, threads=1, progress=False
    )


@pytest.mark.parametrize("damage", ["truncate", "empty", "garbage"])
def test_damaged_store_chunk_is_named_and_recomputed_bit_identical(tmp_path, damage):
    store = tmp_path / "store"
    first = _campaign(store)
    chunks = sorted(store.glob("chunk_*.npz"))
    assert len(chunks) == 4
    manifest = json.loads((store / "manifest.json").read_text())
    assert sorted(manifest["chunks"]) == [p.name for p in chunks]
    victim = chunks[2]
    data = victim.read_bytes()
    if damage == "truncate":  # a truncated copy
        victim.write_bytes(data[: len(data) // 2])
    elif damage == "empty":  # a full disk
        victim.write_bytes(b"")
    else:  # same length, other bytes (the zip still opens: only the checksum tells)
        victim.write_bytes(data[:-64] + bytes(64))
    with pytest.warns(qf.MonteCarloWarning, match=victim.name) as rec:
        resumed = _campaign(store)
    assert "damaged" in str(rec[0].message) and "recomputed" in str(rec[0].message)
    fresh = _campaign()
    for r in (first, resumed):
        assert r.psd_runs.tobytes() == fresh.psd_runs.tobytes()
        assert r.rms.tobytes() == fresh.rms.tobytes()
    assert victim.read_bytes() == data  # rewritten whole
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        _campaign(store)  # and clean from then on


# -- 8. --example ---------------------------------------------------------------------------------
@pytest.mark.parametrize("cmd", COMMANDS)
def test_example_prints_a_config_the_command_accepts(tmp_path, cmd):
    r = _run(cmd, "--example")
    assert r.returncode == 0, r.stderr
    data = tomllib.loads(r.stdout)
    assert data.get("output", {}).get("out")
    p = tmp_path / f"{cmd}.toml"
    p.write_text(r.stdout)
    flat = _load_config(str(p))  # every key known to its table
    ns = build_parser().parse_args([cmd])
    assert all(hasattr(ns, k) for k in flat), [k for k in flat if not hasattr(ns, k)]


def test_frf_example_runs(tmp_path):
    cfg = tmp_path / "frf.toml"
    cfg.write_text(_run("frf", "--example").stdout)
    r = _run("frf", "--config", str(cfg), "--out", str(tmp_path / "o"))
    assert r.returncode == 0, r.stderr
    df = read_csv(tmp_path / "o" / "frf.csv")
    ref = qf.frf(PAPER, 0.055 * PAPER.a, omega=(0.02 * PAPER.omega_n, 0.4 * PAPER.omega_n))
    np.testing.assert_array_equal(df["T_abs"].to_numpy(), ref.T_abs)
