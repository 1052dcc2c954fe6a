"""The command line, end to end in a subprocess (as a user runs it)."""

import csv
import json
import subprocess
import sys

import numpy as np
import pytest
import qzsfric as qf


def _run(*args):
    return subprocess.run(
        [sys.executable, "-m", "qzsfric.cli", *args], capture_output=True, text=True, timeout=300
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
