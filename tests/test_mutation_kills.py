"""Tests written to kill the meaningful survivors of the mutation run (tools/mutation.sh;
docs/development/mutation.md lists every survivor and which test here kills it).

Each test checks a user-facing number against an independent computation (a closed form in
mpmath, scipy, a brute-force evaluation) at a tolerance far below the 1 % / sign / off-by-one
change a mutant makes, with the measured error and the margin stated next to the assertion.
The paper's isolator has kv = kh and L0 = 2 a, which hides swapped or dropped parameters, so
most tests use a deliberately asymmetric isolator.
"""

import math

import mpmath as mp
import numpy as np
import pytest
import qzsfric as qf
from scipy import signal

mp.mp.dps = 30

# No two parameters equal, no ratio a small integer: a swapped or dropped factor shows.
ODD = qf.Isolator(m=2.5, kv=3.0e4, kh=1.2e4, a=0.07, L0=0.13, slip_force=7.0, zeta=0.02)


def test_derived_quantities_of_an_asymmetric_isolator_match_closed_forms():
    m, kv, kh, a, L0, zeta = (mp.mpf(repr(v)) for v in (2.5, 3.0e4, 1.2e4, 0.07, 0.13, 0.02))
    # Closed forms (double rounding of a product/quotient/sqrt chain: a few ulp; 1e-14 is
    # 45 ulp of margin and 1e12 times below a 1 % mutant).
    assert ODD.c == pytest.approx(float(2 * zeta * mp.sqrt(kv * m)), rel=1e-14)
    assert ODD.omega_n == pytest.approx(float(mp.sqrt(kv / m)), rel=1e-14)
    assert ODD.f_n == pytest.approx(float(mp.sqrt(kv / m) / (2 * mp.pi)), rel=1e-14)
    assert ODD.delta == pytest.approx(float(L0 / a), rel=1e-14)
    assert ODD.gamma == pytest.approx(float(kh / kv), rel=1e-14)
    # k0 = kv + kh (1 - L0/a) = 3e4 - 1.2e4 * 6/7 = 19714.28...: cancellation-free here.
    assert ODD.k0 == pytest.approx(float(kv + kh * (1 - L0 / a)), rel=1e-14)
    assert not ODD.is_bistable


def _mc_reference(iso, S0, band, duration, fs, seed, runs, transient, nperseg):
    """Each run rebuilt independently: the same white-noise record through qf.simulate sampled
    at fs, statistics over the samples at t >= transient, the PSD by scipy.signal.welch."""
    out = []
    for i in range(runs):
        exc = qf.white_noise(S0, band, duration, fs, seed=seed, run=i)
        tr = qf.simulate(iso, exc, t_end=(exc.acc.size - 1) / fs, fs_out=fs)
        sel = tr.t >= transient - 1e-12
        acc, u = tr.acc[sel], tr.u[sel]
        _, S = signal.welch(acc, fs, "hann", nperseg, nperseg // 2)
        out.append(
            dict(
                psd=S,
                rms=math.sqrt(float(np.mean(acc**2))),
                mean_acc=float(np.mean(acc)),
                rms_u=math.sqrt(float(np.mean(u**2))),
                max_abs_u=float(np.max(np.abs(u))),
                slip_fraction=float(np.mean(tr.slipping[sel])),
                events=tr.stats["events"],
            )
        )
    return out


@pytest.mark.parametrize("transient", [0.0, 0.5])
def test_monte_carlo_statistics_match_runs_rebuilt_with_simulate_and_scipy(transient):
    S0, band, duration, fs, seed, runs, nps = (
        qf.g2_per_hz(0.1),
        (1.0, 400.0),
        1.5,
        2000.0,
        7,
        3,
        256,
    )
    mc = qf.monte_carlo(
        ODD, runs, S0, band=band, duration=duration, fs=fs, seed=seed, transient=transient,
        nperseg=nps, progress=False, threads=1,
    )  # fmt: skip
    ref = _mc_reference(ODD, S0, band, duration, fs, seed, runs, transient, nps)
    assert mc.status == "complete" and list(mc.runs) == [0, 1, 2] and mc.n_runs == runs
    np.testing.assert_allclose(mc.f, np.arange(nps // 2 + 1) * fs / nps, rtol=1e-15)
    # Same samples, same arithmetic up to summation order: measured differences <= 6e-16
    # relative (PSD 3e-16 of its peak); 1e-12 leaves three decades of margin and is ten
    # orders below a 1 % mutant.
    psd = np.array([r["psd"] for r in ref])
    peak = psd.max()
    np.testing.assert_allclose(mc.psd_runs, psd, rtol=0, atol=1e-12 * peak)
    np.testing.assert_allclose(mc.psd_mean, psd.mean(axis=0), rtol=0, atol=1e-12 * peak)
    # sample standard deviation over runs (ddof = 1), as documented
    std = np.sqrt(((psd - psd.mean(axis=0)) ** 2).sum(axis=0) / (runs - 1))
    np.testing.assert_allclose(mc.psd_std, std, rtol=0, atol=1e-11 * peak)
    rms = np.array([r["rms"] for r in ref])
    np.testing.assert_allclose(mc.rms, rms, rtol=1e-12)
    assert mc.rms_mean == pytest.approx(float(mp.fsum(rms)) / runs, rel=1e-12)
    mean = float(mp.fsum(rms)) / runs
    # the std (0.3 of a mean of 3.9) amplifies the 1e-12 of the RMS values ~13 times: 1e-9
    assert mc.rms_std == pytest.approx(
        math.sqrt(float(mp.fsum((r - mean) ** 2 for r in rms)) / (runs - 1)), rel=1e-9
    )
    for name in ("mean_acc", "rms_u", "max_abs_u", "slip_fraction"):
        want = np.array([r[name] for r in ref])
        # mean_acc is a difference of nearly cancelling sums: absolute 1e-12 of the RMS
        np.testing.assert_allclose(getattr(mc, name), want, rtol=1e-12, atol=1e-12 * rms.max())
    if transient == 0.0:
        # Stick/slip switches per simulated second. (With a transient the campaign divides
        # the events of the whole run by duration - transient: see the mutation-testing notes.)
        events = np.array([r["events"] for r in ref], dtype=float)
        np.testing.assert_allclose(mc.event_rate, events / duration, rtol=1e-15)
        assert events.min() > 50  # the element really switches in these runs
    df = mc.to_dataframe()
    np.testing.assert_array_equal(df["rms_acc"], mc.rms)
    np.testing.assert_array_equal(df["max_abs_u"], mc.max_abs_u)
    np.testing.assert_array_equal(df["run"], [0, 1, 2])
