"""The command line, end to end in a subprocess (as a user runs it)."""

import csv
import json
import subprocess
import sys

import numpy as np
import pytest
import qzsfric as qf
from _exact_csv import read_csv


def _run(*args, module="qzsfric.cli"):
    return subprocess.run(
        [sys.executable, "-m", module, *args], capture_output=True, text=True, timeout=300
    )


def test_element_command_writes_parseable_outputs(tmp_path):
    r = _run("element", "--out", str(tmp_path), "--grid", "50", "--points", "101")
    assert r.returncode == 0, r.stderr
    for name in [
        "hysteresis_loops.csv",
        "hysteresis_loops.png",
        "fourier_coefficients.csv",
        "fourier_coefficients.png",
        "parameters.json",
    ]:
        assert (tmp_path / name).stat().st_size > 0, name
    with open(tmp_path / "fourier_coefficients.csv") as fh:
        header = next(csv.reader(fh))
    assert header[:3] == ["U_m", "f_s_N", "f_c_N"]
    data = np.loadtxt(tmp_path / "fourier_coefficients.csv", delimiter=",", skiprows=1)
    assert data.shape == (50, 8)
    fs, fc = qf.fourier_coefficients(qf.Isolator.paper(), data[:, 0])
    np.testing.assert_allclose(data[:, 1], fs, rtol=1e-15)
    np.testing.assert_allclose(data[:, 2], fc, rtol=1e-15)
    loops = np.loadtxt(tmp_path / "hysteresis_loops.csv", delimiter=",", skiprows=1)
    assert loops.shape == (101, 8) and np.max(np.abs(loops[:, 1::2])) <= 10.0 * (1 + 1e-15)
    params = json.loads((tmp_path / "parameters.json").read_text())
    assert params["slip_force"] == 10.0 and params["slip_deflection_m"] == pytest.approx(
        0.0148618, rel=1e-5
    )


@pytest.mark.parametrize(
    "args,fragment",
    [
        (["--slip-force", "-3"], "slip_force = -3.0 is invalid"),
        (["--zeta", "abc"], "--zeta: invalid float value"),
        (["--L0", "0.2"], "bistable"),
    ],
)
def test_bad_options_give_one_line_errors_and_exit_2(tmp_path, args, fragment):
    r = _run("element", "--out", str(tmp_path), *args)
    assert r.returncode == 2
    assert fragment in r.stderr and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


def test_help_lists_options_with_units():
    r = _run("element", "--help")
    assert r.returncode == 0 and "[N/m]" in r.stdout and "--slip-force" in r.stdout


def test_python_dash_m_qzsfric_is_the_same_command_line(tmp_path):
    # Where the console script is not on PATH (a notebook kernel's environment).
    r = _run("element", "--help", module="qzsfric")
    assert r.returncode == 0 and r.stdout == _run("element", "--help").stdout
    bad = _run("frf", "--Z", "-1", "--out", str(tmp_path), module="qzsfric")
    ref = _run("frf", "--Z", "-1", "--out", str(tmp_path))
    assert bad.returncode == ref.returncode == 2 and bad.stderr == ref.stderr


def test_reproduce_quick_end_to_end(tmp_path):
    r = _run("reproduce", "--out", str(tmp_path), "--quick")
    assert r.returncode == 0, r.stderr
    figs = sorted(p.stem for p in tmp_path.glob("fig*.png"))
    expected = [
        "fig03",
        "fig05a",
        "fig05b",
        "fig06",
        "fig07",
        "fig09a",
        "fig09b",
        "fig10",
        "fig11",
        "fig12",
        "fig13",
        "fig14",
        "fig15",
    ]
    assert [f.split("_")[0] for f in figs] == expected

    for stem in figs:
        df = read_csv(tmp_path / f"{stem}.csv")
        assert len(df) > 0 and df.shape[1] >= 2, stem
        params = json.loads((tmp_path / f"{stem}.parameters.json").read_text())
        assert params, stem
    summary = json.loads((tmp_path / "summary.json").read_text())
    quantities = " | ".join(row["quantity"] for row in summary["rows"])
    for needle in [
        "Zhat = 0.035 (sec 3)",
        "Zhat = 0.055 (sec 3)",
        "Zhat = 0.045 (sec 4.1",
        "Zhat = 0.065 (sec 4.1",
        "natural frequency",
        "dead weight",
        "Fig 15 ordering",
        "input PSD level",
        "resonance peak decreases with slip force",
        "one harmonic is sufficient",
    ]:
        assert needle in quantities, needle
    md = (tmp_path / "summary.md").read_text()
    assert md.count("\n| ") == len(summary["rows"]) + 1  # header + one line per row
    # the paper's numbers the reproduction must hit (HBM stick-slip ranges, within 0.002)
    row = next(r for r in summary["rows"] if "Zhat = 0.055 (sec 3)" in r["quantity"])
    assert "HBM [0.145, 0.183]" in row["qzsfric"]
    assert (
        "22.51 Hz"
        in next(r for r in summary["rows"] if "natural frequency" in r["quantity"])["qzsfric"]
    )
    # the refined peaks and folds it reports are the library's (H = 1 and H = 7, Zhat = 0.055)
    iso = qf.Isolator.paper()
    wn = iso.omega_n
    win = (0.02 * wn, 0.40 * wn)
    r1 = qf.frf(iso, 0.055 * iso.a, omega=win)
    r7 = qf.frf(iso, 0.055 * iso.a, omega=win, harmonics=7)
    row = next(r for r in summary["rows"] if "one harmonic is sufficient" in r["quantity"])
    p1, p7 = r1.peak("abs"), r7.peak("abs")
    assert f"peak X1/Z {p1.T_abs:.3f} vs {p7.T_abs:.3f}" in row["qzsfric"], row
    assert f"jump-down Omega {r1.jump_down[0] / wn:.4f} (H = 1)" in row["qzsfric"], row


def test_frf_sweep_random_commands_and_config(tmp_path):
    cfg = tmp_path / "c.toml"
    out = (tmp_path / "frf").as_posix()
    cfg.write_text(
        f'[isolator]\nslip_force = 20.0\n[excitation]\nZhat = 0.05\n[output]\nout = "{out}"\n'
    )
    r = _run("frf", "--config", str(cfg))
    assert r.returncode == 0, r.stderr
    df = read_csv(tmp_path / "frf" / "frf.csv")
    res = qf.frf(
        qf.Isolator.paper().replace(slip_force=20.0),
        0.05 * 0.08,
        omega=(0.02 * 141.4213562373095, 0.4 * 141.4213562373095),
    )
    np.testing.assert_allclose(df["T_abs"].to_numpy(), res.T_abs, rtol=1e-12)
    np.testing.assert_allclose(df["T_rel"].to_numpy(), res.T_rel, rtol=1e-12)
    params = json.loads((tmp_path / "frf" / "parameters.json").read_text())
    assert params["slip_force"] == 20.0
    # special_points.json: the refined points, with T_abs = |X|/Z of their own coordinates
    sp = json.loads((tmp_path / "frf" / "special_points.json").read_text())
    assert [p["kind"] for p in sp] == [s.kind for s in res.special] and len(sp) >= 4
    for p, s in zip(sp, res.special, strict=True):
        for key in ("omega", "Omega", "T_abs", "T_rel", "Xs", "Xc", "U"):
            assert p[key] == pytest.approx(getattr(s, key), rel=1e-12), (key, p, s)
        assert p["T_abs"] == pytest.approx(np.hypot(p["Xs"], p["Xc"]) / (0.05 * 0.08), rel=1e-12)
    # the printed peak is the refined one
    pk = res.peak("abs")
    assert f"peak T_abs = {pk.T_abs:.3f} at Omega = {pk.Omega:.4f}" in r.stdout, r.stdout
    short = ["--step", "2", "--settle-cycles", "2", "--record-cycles", "2"]
    r = _run("sweep", "--out", str(tmp_path / "sw"), *short)
    assert r.returncode == 0, r.stderr
    sw = read_csv(tmp_path / "sw" / "sweep.csv")
    assert len(sw) == 47
    # the CSV holds the library's sweep (itself checked against a separate integrator)
    ref = qf.stepped_sine(qf.Isolator.paper(), 0.055 * 0.08, qf.paper_omegas(step=2.0), 2, 2)
    columns = {
        "omega_rad_s": "omega",
        "X_max_m": "X_max",
        "T_abs_first_harmonic": "T_abs",
        "T_rel_first_harmonic": "T_rel",
        "T_abs_half_pp": "T_abs_pp",
        "x_mean_m": "x_mean",
    }
    for col, field in columns.items():
        np.testing.assert_allclose(sw[col].to_numpy(), getattr(ref, field), rtol=1e-12, atol=0)
    np.testing.assert_array_equal(sw["slipped"].to_numpy(), ref.slipped)
    # --method dopri5: the same sweep by Dormand-Prince throughout, within the tolerance-level
    # difference of two rtol-1e-8 integrations (1e-4 relative; measured ~1e-6).
    r = _run("sweep", "--out", str(tmp_path / "sw5"), *short, "--method", "dopri5")
    assert r.returncode == 0, r.stderr
    sw5 = read_csv(tmp_path / "sw5" / "sweep.csv")
    np.testing.assert_allclose(sw5["X_max_m"], sw["X_max_m"], rtol=1e-4)
    r = _run("sweep", "--out", str(tmp_path / "sw6"), "--method", "rk4")
    assert r.returncode == 2 and "--method: invalid choice" in r.stderr
    r = _run(
        "random",
        "--out",
        str(tmp_path / "rn"),
        "--runs",
        "2",
        "--duration",
        "4",
        "--nperseg",
        "1024",
    )
    assert r.returncode == 0, r.stderr
    psd_ = np.loadtxt(tmp_path / "rn" / "psd.csv", delimiter=",", skiprows=1)
    assert psd_.shape == (513, 3) and np.all(psd_[:, 1] >= 0)
    mc = qf.monte_carlo(
        qf.Isolator.paper(),
        2,
        qf.g2_per_hz(0.1),
        duration=4.0,
        nperseg=1024,
        transient=2.0,
        seed=0,
        progress=False,
    )
    np.testing.assert_allclose(psd_[:, 0], mc.f, rtol=1e-15)
    np.testing.assert_allclose(psd_[:, 1], mc.psd_mean, rtol=1e-12)
    np.testing.assert_allclose(psd_[:, 2], mc.psd_std, rtol=1e-12)
    assert f"RMS acceleration {mc.rms_mean:.4g}" in r.stdout


@pytest.mark.parametrize(
    "content,fragment",
    [
        ("[isolator]\nslipforce = 20.0\n", "unknown key 'slipforce' in [isolator]"),
        ("[geometry]\na = 1.0\n", "unknown table [geometry]"),
        ("[isolator]\nzeta = -0.5\n", "zeta = -0.5 is invalid"),
        ("[isolator\n", "not valid TOML"),
        ("[numerics]\nnperseg = 100\n", "does not apply to 'qzsfric frf'"),
    ],
)
def test_config_errors_are_one_line_exit_2(tmp_path, content, fragment):
    cfg = tmp_path / "bad.toml"
    cfg.write_text(content)
    r = _run("frf", "--config", str(cfg), "--out", str(tmp_path / "o"))
    assert r.returncode == 2
    assert fragment in r.stderr and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


@pytest.mark.parametrize("cmd", ["reproduce", "frf", "sweep", "random", "element"])
def test_every_command_has_help_with_units(cmd):
    r = _run(cmd, "--help")
    assert r.returncode == 0 and "--out" in r.stdout
    if cmd != "reproduce":
        assert "[N/m]" in r.stdout and "[kg]" in r.stdout
