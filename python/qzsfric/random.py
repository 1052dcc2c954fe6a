"""Random base excitation (band-limited Gaussian white noise) and spectra (Welch PSD, RMS)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _core

__all__ = ["G0", "NoiseExcitation", "g2_per_hz", "psd", "rms", "white_noise"]

#: Standard gravity [m/s^2], for PSDs quoted in g^2/Hz.
G0 = 9.80665


def g2_per_hz(S0_g2: float) -> float:
    """Convert a PSD level from g^2/Hz to (m/s^2)^2/Hz (g = 9.80665 m/s^2).

    >>> round(g2_per_hz(0.1), 4)  # the paper's S0 = 0.1 g^2/Hz
    9.6170
    """
    return float(S0_g2) * G0**2


def _positive(name: str, value: float, allowed: str, *, zero_ok: bool = False) -> float:
    if isinstance(value, bool):
        raise TypeError(f"{name} must be a real number, got {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{name} must be a real number, got {value!r}") from exc
    if not math.isfinite(v) or v < 0 or (v == 0 and not zero_ok):
        raise ValueError(f"{name} = {v!r} is invalid: allowed range is {allowed}")
    return v


def _check_noise(
    S0: float, band: tuple[float, float], duration: float, fs: float
) -> tuple[float, float, float, tuple[float, float]]:
    """Validated (S0, fs, duration, (f_lo, f_hi)) of a white-noise excitation."""
    S0 = _positive("S0", S0, "0 <= S0 < inf [(m/s^2)^2/Hz]", zero_ok=True)
    fs = _positive("fs", fs, "0 < fs < inf [Hz]")
    duration = _positive("duration", duration, "0 < duration < inf [s]")
    try:
        f_lo, f_hi = (float(b) for b in band)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"band must be a pair (f_lo, f_hi) in Hz, got {band!r}") from exc
    if not (math.isfinite(f_lo) and math.isfinite(f_hi) and 0 <= f_lo < f_hi):
        raise ValueError(f"band = {band!r} is invalid: allowed range is 0 <= f_lo < f_hi [Hz]")
    if f_hi > fs / 2:
        raise ValueError(
            f"fs = {fs!r} is invalid for band = {band!r}: "
            f"allowed range is fs >= 2 * f_hi = {2 * f_hi} Hz"
        )
    return S0, fs, duration, (f_lo, f_hi)


def _seed(seed: int, name: str = "seed") -> int:
    if (
        isinstance(seed, bool)
        or not isinstance(seed, (int, np.integer))
        or not 0 <= int(seed) < 2**64
    ):
        raise ValueError(
            f"{name} = {seed!r} is invalid: allowed range is integers 0 <= {name} < 2^64"
        )
    return int(seed)


@dataclass(frozen=True)
class NoiseExcitation:
    """Sampled base acceleration from :func:`white_noise` (linear between samples).

    Attributes: ``acc`` [m/s^2] samples at ``fs`` [Hz], ``S0`` one-sided PSD
    [(m/s^2)^2/Hz] on ``band`` [Hz], ``seed`` and ``run`` (the stream is a function of both),
    ``variance`` the exact per-sample variance (S0 times the in-band bandwidth).

    A record of ``duration`` T holds ``round(T fs)`` samples at t = k/fs and is simulated up to
    ``t_end = T``: the stream's next sample (at t = T, the first sample of a longer record)
    closes the last interval. The base displacement and velocity that go with it
    (:meth:`base_motion`) are band-limited like the acceleration, so the absolute displacement
    ``x = u + z`` of a simulation does not drift.
    """

    acc: NDArray[np.float64] = field(repr=False)
    fs: float
    S0: float
    band: tuple[float, float]
    seed: int
    run: int
    variance: float
    #: The stream's sample at t = duration (closes the last interval of the record).
    next_sample: float = field(default=math.nan, repr=False)

    @property
    def duration(self) -> float:
        """Length of the record [s] (samples / fs)."""
        return self.acc.size / self.fs

    @property
    def t(self) -> NDArray[np.float64]:
        """Sample times [s]."""
        return np.arange(self.acc.size) / self.fs

    def _samples(self) -> NDArray[np.float64]:
        """The samples the integrator follows: ``acc`` and the stream's next sample."""
        if math.isfinite(self.next_sample):
            return np.append(self.acc, self.next_sample)
        return np.asarray(self.acc, dtype=np.float64)

    def base_motion(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Base displacement z [m] and velocity z' [m/s] at the sample times (``acc.size + 1``
        samples, t = 0 .. duration), band-limited like the acceleration.

        Computed in the frequency domain from the same record (taken as one period):
        Z(f) = -A(f) / (2 pi f)^2 and Z'(f) = A(f) / (i 2 pi f) on the bins from the band's lower
        edge less the synthesis leakage (4 fs / 2^16), at least f_lo / 2 and one cycle per
        record, and zero below: the components below the band, which white noise in the band
        does not have, would make the displacement a random walk. So z'' is ``acc`` without
        those components (measured for the paper's 100 s record: 0.06 % of its RMS, mostly at
        the two ends of the record), and z, z' are stationary: no drift of twice-integrated
        samples.
        """
        a = self._samples()
        n = a.size
        A = np.fft.rfft(a)
        f = np.fft.rfftfreq(n, 1.0 / self.fs)
        keep = f >= self._f_cut(n)
        w = 2.0 * np.pi * np.where(keep, f, 1.0)
        z = np.fft.irfft(np.where(keep, -A / w**2, 0.0), n)
        v = np.fft.irfft(np.where(keep, A / (1j * w), 0.0), n)
        return z, v

    def _f_cut(self, n: int) -> float:
        # the band and its synthesis leakage (a few bins fs / 2^16 below f_lo, see white_noise),
        # never below one cycle per record
        return max(self.band[0] - 4.0 * self.fs / 2**16, 0.5 * self.band[0], self.fs / n)

    def displacement(self, t: ArrayLike) -> NDArray[np.float64]:
        """Band-limited base displacement z(t) [m] at times ``t`` [s] in [0, duration]
        (:meth:`base_motion` at the samples, cubic Hermite in z and z' between them)."""
        z, v = self.base_motion()
        tt = np.asarray(t, dtype=np.float64)
        h = 1.0 / self.fs
        x = tt * self.fs
        near = np.rint(x)
        x = np.where(np.abs(x - near) < 1e-9, near, x)  # on a sample: that sample exactly
        k = np.clip(np.floor(x).astype(np.int64), 0, z.size - 2)
        s = x - k
        h00 = (1 + 2 * s) * (1 - s) ** 2
        h10 = s * (1 - s) ** 2
        h01 = s * s * (3 - 2 * s)
        h11 = s * s * (s - 1)
        return h00 * z[k] + h10 * h * v[k] + h01 * z[k + 1] + h11 * h * v[k + 1]


def _band_limited_x(exc: object, d: dict[str, Any]) -> dict[str, Any]:
    """A simulation's output ``d`` with ``x = u + z`` taken with the band-limited base
    displacement of a :func:`white_noise` record (``u``, the physics, is untouched); any other
    excitation passes through."""
    if isinstance(exc, NoiseExcitation) and "x" in d and "u" in d and "t" in d:
        d = dict(d)
        d["x"] = np.asarray(d["u"]) + exc.displacement(np.asarray(d["t"]))
    return d


def white_noise(
    S0: float,
    band: tuple[float, float] = (1.0, 500.0),
    duration: float = 100.0,
    fs: float = 5000.0,
    seed: int = 0,
    *,
    run: int = 0,
) -> NoiseExcitation:
    """Gaussian band-limited white-noise base acceleration.

    Parameters
    ----------
    S0 : float
        One-sided PSD inside the band [(m/s^2)^2/Hz]. Use :func:`g2_per_hz` for g^2/Hz
        (the paper: ``g2_per_hz(0.1)``).
    band : (f_lo, f_hi)
        Band edges [Hz], 0 <= f_lo < f_hi <= fs/2. The paper uses 1-500 Hz.
    duration : float
        Record length [s].
    fs : float
        Sampling rate [Hz].
    seed, run : int
        The record is a pure function of (seed, run); a Monte Carlo campaign uses run = 0..N-1.

    Returns
    -------
    NoiseExcitation
        ``acc`` has zero mean, an exactly Gaussian marginal with variance ``S0 (f_hi - f_lo)``
        (to one frequency bin) and a flat one-sided PSD S0 in the band; outside it the PSD
        falls off within a few bins (fs / 2^16) of the edges. Generated by spectral synthesis
        with weighted overlap-add (see ``rust/src/random/noise.rs``).
    """
    S0, fs, duration, (f_lo, f_hi) = _check_noise(S0, band, duration, fs)
    n = int(round(duration * fs))
    if n < 1 or n > 2**34:
        raise ValueError(f"duration * fs = {duration * fs!r} samples is invalid: allowed 1 .. 2^34")
    seed = _seed(seed)
    run = _seed(run, "run")
    # one sample more than the record: the stream is prefix-stable (a longer record starts with
    # the shorter one), and the extra sample closes the last interval so t_end = duration runs
    spec = _core.NoiseSpec(S0, f_lo, f_hi, fs)
    ext = np.asarray(_core.white_noise(spec, n + 1, seed, run))
    acc = np.ascontiguousarray(ext[:n])
    var = float(spec.variance())
    return NoiseExcitation(
        acc=acc,
        fs=fs,
        S0=S0,
        band=(f_lo, f_hi),
        seed=seed,
        run=run,
        variance=var,
        next_sample=float(ext[n]),
    )


def _default_nperseg(fs: float, n: int) -> int:
    # about 1 Hz resolution, a power of two, at most the record length
    k = 2 ** int(round(math.log2(max(fs, 8.0))))
    return int(min(k, n))


def psd(
    x: ArrayLike, fs: float, nperseg: int | None = None, noverlap: int | None = None
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Welch power spectral density: Hann window, mean removed per segment, one-sided density.

    Identical to ``scipy.signal.welch(x, fs, "hann", nperseg, noverlap)`` (tested), computed
    by the same streaming Rust accumulator that Monte Carlo runs use.

    Parameters
    ----------
    x : array
        Samples (e.g. acceleration [m/s^2]).
    fs : float
        Sampling rate [Hz].
    nperseg : int, optional
        Samples per segment; default the power of two nearest fs (about 1 Hz resolution),
        at most len(x).
    noverlap : int, optional
        Overlap in samples; default nperseg // 2.

    Returns
    -------
    f [Hz], S [(unit)^2/Hz] with ``sum(S) * (f[1] - f[0])`` ~ variance of x.
    """
    arr = np.ascontiguousarray(np.asarray(x, dtype=np.float64).ravel())
    fs = _positive("fs", fs, "0 < fs < inf [Hz]")
    if arr.size < 8:
        raise ValueError(f"x has {arr.size} samples: at least 8 are needed for a PSD")
    if not np.all(np.isfinite(arr)):
        raise ValueError("x contains NaN or infinite values")
    if nperseg is None:
        nperseg = _default_nperseg(fs, arr.size)
    if not isinstance(nperseg, (int, np.integer)) or not 8 <= nperseg <= arr.size:
        raise ValueError(
            f"nperseg = {nperseg!r} is invalid: "
            f"allowed range is 8 <= nperseg <= len(x) = {arr.size}"
        )
    if noverlap is None:
        noverlap = nperseg // 2
    if not isinstance(noverlap, (int, np.integer)) or not 0 <= noverlap < nperseg:
        raise ValueError(
            f"noverlap = {noverlap!r} is invalid: "
            f"allowed range is 0 <= noverlap < nperseg = {nperseg}"
        )
    f, S, _ = _core.welch(arr, fs, int(nperseg), int(noverlap))
    return np.asarray(f), np.asarray(S)


def rms(x: ArrayLike) -> float:
    """Root mean square of x (same unit as x)."""
    arr = np.asarray(x, dtype=np.float64)
    if arr.size == 0:
        raise ValueError("x is empty: the RMS of no samples is undefined")
    return float(np.sqrt(np.mean(arr * arr)))
