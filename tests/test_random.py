"""Band-limited white noise and Welch spectra against scipy and statistical expectations."""

import math

import numpy as np
import pytest
import qzsfric as qf
import scipy.constants as sc
import scipy.signal as ss
import scipy.stats as st

S0 = qf.g2_per_hz(0.1)  # the paper's 0.1 g^2/Hz in (m/s^2)^2/Hz


@pytest.fixture(scope="module")
def long_record():
    # 400 s at 5 kHz: 2e6 samples, about 2 B T = 4e5 independent values.
    return qf.white_noise(S0, band=(1.0, 500.0), duration=400.0, fs=5000.0, seed=2024)


def test_g2_conversion():
    # g2_per_hz multiplies by G0^2 with G0 the standard gravity (CODATA/ISO 80000-3 value,
    # scipy.constants.g): a 1 % error in either fails.
    assert qf.G0 == sc.g == 9.80665
    assert qf.g2_per_hz(1.0) == pytest.approx(sc.g**2, rel=1e-15)
    assert qf.g2_per_hz(0.1) == pytest.approx(0.1 * sc.g**2, rel=1e-15)
    assert S0 == pytest.approx(9.6170, abs=5e-5)  # the docstring's worked value


# Relative standard deviation of a variance estimate of Gaussian noise band-limited to B over T
# seconds: sigma = 1/sqrt(B T). Measured over independent records (seeds 1000..): 0.88 % at
# T = 25 s (100 records), 0.51 % at 100 s (100), 0.25 % at 400 s (40), against 0.90, 0.45,
# 0.22 % from the formula; the mean over the 40 x 400 s records was +0.013 % +- 0.039 %
# (no bias). The in-band Welch mean over ~400 bins is such an estimate (its bins are the
# record's variance spread over the band).
def _sigma_level(bandwidth, duration):
    return 1.0 / math.sqrt(bandwidth * duration)


def test_in_band_psd_level_within_four_sigma(long_record):
    e = long_record
    f, S = qf.psd(e.acc, e.fs, nperseg=4096)
    df = f[1] - f[0]
    inband = (f >= 1.0 + 2 * df) & (f <= 500.0 - 2 * df)
    level = S[inband].mean() / S0 - 1
    # Measured -0.50 % on this record (seed 2024, 400 s): -2.2 sigma with sigma = 0.22 %.
    assert abs(level) < 4 * _sigma_level(499.0, 400.0), level  # 0.90 %
    # every in-band bin within the chi-square spread of a 976-segment average (+-15 % is > 4 sigma;
    # measured max 10.3 %)
    assert np.all(np.abs(S[inband] / S0 - 1) < 0.15)


def test_white_noise_level_within_half_a_percent_over_1600_s():
    """The generated level S0 itself (not only its spread): eight independent 200 s records
    (1600 s in all, sigma = 1/sqrt(499 Hz 1600 s) = 0.11 %) average to S0 within 4 sigma
    = 0.45 %, so a 1 % error in the generator's level fails. Measured +0.036 %."""
    levels = []
    for run in range(8):
        e = qf.white_noise(S0, band=(1.0, 500.0), duration=200.0, fs=5000.0, seed=0, run=run)
        f, S = qf.psd(e.acc, e.fs, nperseg=4096)
        df = f[1] - f[0]
        inband = (f >= 1.0 + 2 * df) & (f <= 500.0 - 2 * df)
        levels.append(S[inband].mean() / S0)
    level = np.mean(levels) - 1
    assert abs(level) < 4 * _sigma_level(499.0, 1600.0), (level, levels)


def test_out_of_band_at_least_40_dB_below():
    e = qf.white_noise(S0, band=(50.0, 500.0), duration=100.0, fs=5000.0, seed=5)
    f, S = qf.psd(e.acc, e.fs, nperseg=4096)
    df = f[1] - f[0]
    # Hann main lobe is +-2 bins; beyond 3 bins from an edge the generator's own leakage
    # (sine-window WOLA, 2^16-sample blocks) is far below the Welch estimate's. Bins 0 and 1
    # are excluded: the per-segment mean removal (scipy's detrend="constant", reproduced
    # exactly) leaks in-band power there (-31 dB here, the same with scipy.signal.welch); a
    # full-record periodogram shows < -60 dB below 45 Hz.
    out = ((f <= 50.0 - 3 * df) & (f >= 2 * df)) | (f >= 500.0 + 3 * df)
    # measured -47.1 dB (the Welch estimate's own Hann leakage), -67.7 dB and -65.5 dB below and
    # above the band in the full-record periodogram; asserted -45, -60, -60 dB
    assert 10 * np.log10(S[out].max() / S0) < -45
    X = np.fft.rfft(e.acc)
    fr = np.fft.rfftfreq(e.acc.size, 1 / e.fs)
    P = np.abs(X) ** 2 * 2 / (e.fs * e.acc.size)
    assert 10 * np.log10(P[fr < 45].mean() / S0) < -60  # rectangular-window leakage only
    assert 10 * np.log10(P[fr > 505].mean() / S0) < -60


def test_variance_zero_mean_and_gaussian_marginal(long_record):
    x = long_record.acc
    var = long_record.variance
    # The declared variance is S0 times the band summed over the generator's 2^16-sample block
    # bins (0.076 Hz wide, 1.5e-4 of the band): measured 7.5e-5 below S0 * 499 Hz.
    assert var == pytest.approx(S0 * 499.0, rel=1.6e-4)
    n_eff = 2 * 499.0 * 400.0
    sigma = math.sqrt(var)
    assert abs(x.mean()) < 5 * sigma / math.sqrt(n_eff)
    assert x.var() == pytest.approx(var, rel=5 * math.sqrt(2 / n_eff))
    z = x / sigma
    assert abs(st.skew(z)) < 5 * math.sqrt(6 / n_eff)
    assert abs(st.kurtosis(z)) < 5 * math.sqrt(24 / n_eff)
    # Kolmogorov distance to N(0, 1) of 400 000 nearly independent samples (every 5th: 1 kHz
    # for a 500 Hz band): the 99.99 % quantile is 2.23/sqrt(4e5) = 0.0035; measured 0.0012.
    ks = st.kstest(z[::5], "norm").statistic
    assert ks < 0.0035


def test_reproducible_from_seed_and_run():
    a = qf.white_noise(S0, duration=2.0, seed=3, run=7)
    b = qf.white_noise(S0, duration=2.0, seed=3, run=7)
    c = qf.white_noise(S0, duration=2.0, seed=3, run=8)
    d = qf.white_noise(S0, duration=2.0, seed=4, run=7)
    np.testing.assert_array_equal(a.acc, b.acc)
    assert not np.array_equal(a.acc, c.acc) and not np.array_equal(a.acc, d.acc)
    # a longer record starts with the shorter one (a stream, not a block)
    e = qf.white_noise(S0, duration=5.0, seed=3, run=7)
    np.testing.assert_array_equal(e.acc[: a.acc.size], a.acc)
    assert a.duration == 2.0 and a.t[1] == pytest.approx(1 / 5000.0)


@pytest.mark.parametrize(
    "nperseg,noverlap,n",
    # 64/63: a shorter record (scipy.signal.welch takes ~0.3 ms per segment: 16 s for 50 k)
    [(4096, 2048, 50_003), (1000, 300, 50_003), (257, 0, 50_003), (64, 63, 5_003)],
)
def test_psd_equals_scipy_welch(nperseg, noverlap, n):
    rng = np.random.default_rng(0)
    x = rng.standard_normal(n) * 3 + 1.5
    f, S = qf.psd(x, 2000.0, nperseg, noverlap)
    f2, S2 = ss.welch(x, 2000.0, "hann", nperseg, noverlap)
    np.testing.assert_array_equal(f, f2)
    # Same operations in another order: measured <= 3.0e-14 relative per bin (the largest at
    # the DC bin, which the mean removal leaves ~1e-3 of the level); 1e-13 keeps a 3x margin.
    np.testing.assert_allclose(S, S2, rtol=1e-13, atol=0)


def test_psd_integrates_to_variance_and_rms():
    rng = np.random.default_rng(1)
    x = rng.standard_normal(200_000)
    f, S = qf.psd(x, 100.0)
    assert np.sum(S) * (f[1] - f[0]) == pytest.approx(np.var(x), rel=0.02)
    assert qf.rms([3.0, -4.0]) == pytest.approx(math.sqrt(12.5), rel=1e-15)


@pytest.mark.parametrize(
    "kwargs,fragment",
    [
        (dict(S0=-1.0), "S0 = -1.0"),
        (dict(S0=1.0, band=(10.0, 5.0)), "band"),
        (dict(S0=1.0, band=(1.0, 500.0), fs=800.0), "fs = 800.0"),
        (dict(S0=1.0, duration=0.0), "duration = 0.0"),
        (dict(S0=1.0, seed=-1), "seed = -1"),
        (dict(S0=float("nan")), "S0 = nan"),
    ],
)
def test_white_noise_bad_inputs(kwargs, fragment):
    with pytest.raises(ValueError, match=fragment.replace("(", r"\(").replace(")", r"\)")):
        qf.white_noise(**kwargs)


def test_psd_bad_inputs():
    with pytest.raises(ValueError, match="nperseg"):
        qf.psd(np.zeros(100), 10.0, nperseg=200)
    with pytest.raises(ValueError, match="NaN"):
        qf.psd([1.0] * 10 + [float("nan")], 10.0)
    with pytest.raises(ValueError, match="fs = 0.0"):
        qf.psd(np.zeros(100), 0.0)
    with pytest.raises(ValueError, match="empty"):
        qf.rms([])
