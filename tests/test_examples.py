"""The example configs shipped with the package run through the CLI as a user runs them.

Each ``python/qzsfric/_examples/<command>.toml`` (``examples/<command>.toml`` links to it) is
passed to ``qzsfric <command> --config``; the command line shrinks the slow settings (a later
option wins over the file), the outputs are checked against numbers computed independently, and
every key of every example, also the commented-out alternatives, must be an option of its
command.
"""

import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import qzsfric as qf
from _exact_csv import read_csv
from scipy.optimize import brentq

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[1]
PACKAGED = Path(qf.__file__).resolve().parent / "_examples"
COMMANDS = ["frf", "sweep", "random", "element", "reproduce"]


def _run(*args):
    return subprocess.run(
        [sys.executable, "-m", "qzsfric.cli", *args], capture_output=True, text=True, timeout=300
    )


def _example(cmd):
    return PACKAGED / f"{cmd}.toml"


def _col(df, name):
    """The column called `name`, or `name_<unit>` (the CSV headers may carry units)."""
    hits = [c for c in df.columns if c == name or c.startswith(name + "_")]
    assert len(hits) >= 1, (name, list(df.columns))
    return df[min(hits, key=len)].to_numpy()


def test_every_command_has_an_example_linked_from_examples_dir():
    for cmd in COMMANDS:
        assert _example(cmd).is_file(), cmd
        link = ROOT / "examples" / f"{cmd}.toml"
        if link.exists():  # a source checkout (the installed package has no examples/)
            assert link.is_symlink() and link.resolve() == (
                ROOT / "python" / "qzsfric" / "_examples" / f"{cmd}.toml"
            )


@pytest.mark.parametrize("cmd", COMMANDS)
def test_every_key_is_an_option_of_its_command(cmd):
    text = _example(cmd).read_text()
    keys = [k for table in tomllib.loads(text).values() for k in table]
    # commented-out alternatives "# key = value" must be valid keys as well
    keys += re.findall(r"^#\s*([A-Za-z_][\w-]*)\s*=", text, flags=re.M)
    assert keys
    r = _run(cmd, "--help")
    assert r.returncode == 0, r.stderr
    options = set(re.findall(r"--[\w-]+", r.stdout))
    for key in keys:
        assert "--" + key.replace("_", "-") in options, (cmd, key)


def test_frf_example_reproduces_the_papers_stick_slip_range(tmp_path):
    r = _run("frf", "--config", str(_example("frf")), "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr
    for name in ["frf.csv", "frf_abs.png", "frf_rel.png", "special_points.json"]:
        assert (tmp_path / name).stat().st_size > 0, name
    cfg = tomllib.loads(_example("frf").read_text())
    iso = qf.Isolator(**cfg["isolator"])
    df = read_csv(tmp_path / "frf.csv")
    Omega, T_abs = _col(df, "omega") / iso.omega_n, _col(df, "T_abs")
    assert np.all(np.isfinite(T_abs)) and np.all(T_abs > 0)
    ex = cfg["excitation"]
    assert Omega.min() == pytest.approx(ex["Omega_min"], rel=1e-6)
    assert Omega.max() >= ex["Omega_max"] * (1 - 1e-6)
    # Stick-slip on the upper branch for Zhat = 0.055: the paper's plots show Omega in
    # [0.145, 0.183] (read to +-0.002); the slip onset is where U reaches d, the jump-down where
    # the upper branch folds.
    stuck = _col(df, "stuck").astype(bool)
    slipping = Omega[~stuck]
    assert slipping.min() == pytest.approx(0.145, abs=0.002)
    assert slipping.max() == pytest.approx(0.183, abs=0.002)


def test_sweep_example_agrees_with_harmonic_balance(tmp_path):
    # 20-40 rad/s by 2 rad/s: Omega 0.14-0.28, through the slip range and onto the lower branch.
    r = _run(
        "sweep", "--config", str(_example("sweep")), "--out", str(tmp_path),
        "--w-min", "20", "--w-max", "40", "--step", "2",
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "sweep.png").stat().st_size > 0
    df = read_csv(tmp_path / "sweep.csv")
    omega, T_abs = _col(df, "omega"), _col(df, "T_abs_first_harmonic")
    assert len(omega) == 21  # 20, 22, ..., 40, 38, ..., 20
    # Above the jump-down (Omega > 0.19) the harmonic-balance branch is unique: the first
    # harmonic of the settled time response agrees with it to 6.6e-4 measured (tolerance 0.5 %,
    # for the settling left after 10 cycles and the higher harmonics HB ignores).
    cfg = tomllib.loads(_example("sweep").read_text())
    iso = qf.Isolator(**cfg["isolator"])
    Z = cfg["excitation"]["Zhat"] * iso.a
    hb = qf.frf(iso, Z, omega=(26.0, 42.0))
    order = np.argsort(hb.omega)
    sel = omega >= 28.0
    T_hb = np.interp(omega[sel], hb.omega[order], hb.T_abs[order])
    np.testing.assert_allclose(T_abs[sel], T_hb, rtol=0.005)


def test_random_example_isolates_and_satisfies_parseval(tmp_path):
    r = _run(
        "random", "--config", str(_example("random")), "--out", str(tmp_path),
        "--runs", "2", "--duration", "8", "--transient", "1",
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "psd.png").stat().st_size > 0
    psd = read_csv(tmp_path / "psd.csv")
    runs = read_csv(tmp_path / "runs.csv")
    assert len(runs) == 2
    f, S = psd.iloc[:, 0].to_numpy(), psd.iloc[:, 1].to_numpy()
    assert np.all(S >= 0) and np.all(np.isfinite(S))
    rms = _col(runs, "rms_acc")
    # Parseval: the area under the mean PSD estimates the mean square (Welch's average of
    # Hann-windowed segments is an estimate, not an identity: 0.7 % for this seed, -2.3 % to
    # +3.3 % over seeds 0-3 measured; tolerance 5 %).
    ms = float(np.sum(0.5 * (S[1:] + S[:-1]) * np.diff(f)))
    assert ms == pytest.approx(np.mean(rms**2), rel=0.05)
    # The input's RMS is sqrt(S0 * (500 - 1 Hz)) = 69 m/s^2; the isolator passes about a tenth
    # (0.109-0.119 over seeds 0-3).
    S0 = qf.g2_per_hz(tomllib.loads(_example("random").read_text())["excitation"]["S0_g2"])
    assert 0.02 < np.mean(rms) / np.sqrt(S0 * 499.0) < 0.3


def test_element_example_matches_the_closed_form_dissipation(tmp_path):
    r = _run("element", "--config", str(_example("element")), "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "hysteresis_loops.png").stat().st_size > 0
    cfg = tomllib.loads(_example("element").read_text())
    p = cfg["isolator"]
    df = read_csv(tmp_path / "fourier_coefficients.csv")
    U, fc = _col(df, "U"), _col(df, "f_c")
    assert len(U) == cfg["numerics"]["grid"]

    # slip deflection: root of g(d) = slip force, by bracketing, independent of qzsfric
    def g(s):
        return (p["kv"] + p["kh"] * (1 - p["L0"] / np.sqrt(s * s + p["a"] ** 2))) * s

    d = brentq(lambda s: g(s) - p["slip_force"], 0.0, 10 * p["a"], xtol=1e-16, rtol=1e-15)
    # f_c = 0 when stuck (U <= d), (4 muN / pi)(1 - d/U) when it slips
    expected = np.where(U > d, 4 * p["slip_force"] / np.pi * (1 - d / np.maximum(U, d)), 0.0)
    # measured 3.7e-14 relative where it slips, exactly 0 where stuck; tolerance 1e-12
    np.testing.assert_allclose(fc, expected, rtol=1e-12, atol=1e-12 * p["slip_force"])


def test_reproduce_example_is_accepted(tmp_path):
    # The example's own out and quick are overridden: --quick for a test-sized run.
    r = _run("reproduce", "--config", str(_example("reproduce")), "--out", str(tmp_path),
             "--quick", "--quiet")  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "summary.md").stat().st_size > 0
    assert len(list(tmp_path.glob("fig*.png"))) >= 10


DOC_PAGES = sorted((ROOT / "docs").rglob("*.md"))


@pytest.mark.parametrize("page", DOC_PAGES, ids=[str(p.relative_to(ROOT)) for p in DOC_PAGES])
def test_documentation_code_runs_as_written(page, tmp_path, monkeypatch):
    """Every python block of a documentation page, in order, in one namespace."""
    blocks = re.findall(r"^```python\n(.*?)^```", page.read_text(), flags=re.S | re.M)
    if not blocks:
        return  # a page without code (its text is built by Sphinx with warnings as errors)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    monkeypatch.chdir(tmp_path)
    namespace = {"__name__": "__docs__"}
    for code in blocks:
        exec(compile(code, str(page), "exec"), namespace)
    plt.close("all")
