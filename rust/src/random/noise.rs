//! Band-limited Gaussian white noise with a flat one-sided PSD `s0` on `[f_lo, f_hi]`.
//!
//! Spectral synthesis with weighted overlap-add: blocks of `n` samples are synthesised in the
//! frequency domain (independent complex Gaussian bins inside the band, zero outside), windowed
//! by `w(k) = sin(pi (k + 1/2) / n)` and overlap-added with hop `n/2`. Since `w(k)^2 + w(k +
//! n/2)^2 = 1`, the variance is exactly `s0 (number of in-band bins) fs / n` ~= `s0 (f_hi - f_lo)`
//! at every sample, the marginal is exactly Gaussian (a linear combination of Gaussians), and
//! the spectrum is the flat band convolved with the window's spectrum: leakage beyond a few
//! bins `fs/n` of the band edges falls off like the window's sidelobes (the sine window's sidelobes
//! decay like 1/f^2), so with `n = 2^16` at 5 kHz the band edges are sharp to about 0.3 Hz.
//!
//! Reproducibility: the stream of run `i` of a campaign with seed `seed` is a pure function of
//! `(seed, i)` (a Xoshiro256++ generator seeded by SplitMix64 of both), never of thread count
//! or scheduling.

use std::f64::consts::PI;
use std::sync::Arc;

use num_complex::Complex64;
use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};
use rand_xoshiro::Xoshiro256PlusPlus;
use realfft::{ComplexToReal, RealFftPlanner};

use crate::error::{invalid, non_negative, positive, Result};

/// Specification of band-limited white noise.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NoiseSpec {
    /// One-sided PSD inside the band [(unit)^2/Hz], e.g. (m/s^2)^2/Hz for base acceleration.
    pub s0: f64,
    /// Lower band edge [Hz], >= 0.
    pub f_lo: f64,
    /// Upper band edge [Hz], <= fs/2.
    pub f_hi: f64,
    /// Sampling rate [Hz].
    pub fs: f64,
}

impl NoiseSpec {
    pub fn validate(&self) -> Result<()> {
        non_negative("S0", self.s0, "0 <= S0 < inf [(unit)^2/Hz]")?;
        positive("fs", self.fs, "0 < fs < inf [Hz]")?;
        non_negative("band[0]", self.f_lo, "0 <= band[0] < band[1] [Hz]")?;
        if !(self.f_hi.is_finite() && self.f_hi > self.f_lo) {
            return invalid("band[1]", self.f_hi, "band[0] < band[1] <= fs/2 [Hz]");
        }
        if self.f_hi > 0.5 * self.fs {
            return invalid("fs", self.fs, "fs >= 2 band[1] (Nyquist) [Hz]");
        }
        Ok(())
    }
}

/// Seed of run `run` of a campaign seeded with `seed` (SplitMix64 finaliser of both).
pub fn run_seed(seed: u64, run: u64) -> u64 {
    let mut z = seed
        ^ run
            .wrapping_mul(0x9E37_79B9_7F4A_7C15)
            .wrapping_add(0xD1B5_4A32_D192_ED03);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Default synthesis block length, 2^16 samples: band edges sharp to a few fs/2^16 (0.08 Hz
/// per bin at 5 kHz) and 1.5 MB of buffers. Independent of the record length, so that a longer
/// record starts with the shorter one.
pub const DEFAULT_BLOCK: usize = 1 << 16;

/// A stream of noise samples (see module docs).
pub struct NoiseStream {
    n: usize,
    rng: Xoshiro256PlusPlus,
    fft: Arc<dyn ComplexToReal<f64>>,
    spectrum: Vec<Complex64>,
    scratch: Vec<Complex64>,
    block: Vec<f64>,
    window: Vec<f64>,
    /// Second half of the previous windowed block, waiting for the next block's first half.
    tail: Vec<f64>,
    /// Ready output samples and read position.
    ready: Vec<f64>,
    pos: usize,
    k_lo: usize,
    k_hi: usize,
    amp: f64,
}

impl NoiseStream {
    /// Stream for run `run` of a campaign seeded with `seed`; `block` = synthesis block length
    /// (a power of two >= 16; `None` for [`DEFAULT_BLOCK`]).
    pub fn new(spec: &NoiseSpec, seed: u64, run: u64, block: Option<usize>) -> Result<Self> {
        spec.validate()?;
        let n = block.unwrap_or(DEFAULT_BLOCK);
        if n < 16 || !n.is_power_of_two() || n > (1 << 24) {
            return invalid("block", n as f64, "a power of two, 16 <= block <= 2^24");
        }
        let df = spec.fs / n as f64;
        let k_lo = (spec.f_lo / df).ceil() as usize;
        let k_hi = ((spec.f_hi / df).floor() as usize).min(n / 2);
        // E|X_k|^2 = s0 fs n / 2 for in-band bins; x = irfft(X) / n. Complex Gaussian bins:
        // real and imaginary parts each of variance s0 fs n / 4. DC and Nyquist bins must be
        // real: variance s0 fs n / 2 for the real part, then (two-sided) they count once.
        let amp = (spec.s0 * spec.fs * n as f64 / 4.0).sqrt() / n as f64;
        let mut planner = RealFftPlanner::<f64>::new();
        let fft = planner.plan_fft_inverse(n);
        let spectrum = fft.make_input_vec();
        let scratch = fft.make_scratch_vec();
        let block = fft.make_output_vec();
        let window = (0..n)
            .map(|k| (PI * (k as f64 + 0.5) / n as f64).sin())
            .collect();
        let mut s = NoiseStream {
            n,
            rng: Xoshiro256PlusPlus::seed_from_u64(run_seed(seed, run)),
            fft,
            spectrum,
            scratch,
            block,
            window,
            tail: vec![0.0; n / 2],
            ready: Vec::with_capacity(n / 2),
            pos: 0,
            k_lo,
            k_hi,
            amp,
        };
        // Prime: the first half-block output overlaps a (virtual) previous block; synthesise one
        // block and discard its first half so that every output sample has sum w^2 = 1.
        s.synthesise();
        s.tail.copy_from_slice(&s.block[n / 2..]);
        s.ready.clear();
        s.pos = 0;
        Ok(s)
    }

    /// Exact variance of every sample: `s0 * df * (in-band bins)`, df = fs/n, with the DC and
    /// Nyquist bins counting one half (the two-sided sum of E|X_k|^2 is `2 amp^2` per two-sided
    /// bin: 2 per in-band bin, 1 for DC/Nyquist).
    pub fn variance(&self) -> f64 {
        let mut bins = 0.0;
        for k in self.k_lo..=self.k_hi {
            bins += if k == 0 || k == self.n / 2 { 1.0 } else { 2.0 };
        }
        2.0 * self.amp * self.amp * bins
    }

    fn synthesise(&mut self) {
        for (k, c) in self.spectrum.iter_mut().enumerate() {
            *c = if k >= self.k_lo && k <= self.k_hi {
                let re: f64 = StandardNormal.sample(&mut self.rng);
                let im: f64 = StandardNormal.sample(&mut self.rng);
                if k == 0 || k == self.n / 2 {
                    Complex64::new(re * std::f64::consts::SQRT_2 * self.amp, 0.0)
                } else {
                    Complex64::new(re * self.amp, im * self.amp)
                }
            } else {
                Complex64::new(0.0, 0.0)
            };
        }
        // process_with_scratch only fails on wrong buffer lengths, which are fixed above.
        let _ =
            self.fft
                .process_with_scratch(&mut self.spectrum, &mut self.block, &mut self.scratch);
        for (b, w) in self.block.iter_mut().zip(&self.window) {
            *b *= w;
        }
    }

    /// Fills `out` with the next samples of the stream.
    pub fn fill(&mut self, out: &mut [f64]) {
        let mut i = 0;
        while i < out.len() {
            if self.pos == self.ready.len() {
                self.synthesise();
                let h = self.n / 2;
                self.ready.clear();
                for k in 0..h {
                    self.ready.push(self.tail[k] + self.block[k]);
                }
                self.tail.copy_from_slice(&self.block[h..]);
                self.pos = 0;
            }
            let m = (self.ready.len() - self.pos).min(out.len() - i);
            out[i..i + m].copy_from_slice(&self.ready[self.pos..self.pos + m]);
            self.pos += m;
            i += m;
        }
    }
}

/// `n_samples` of noise for run `run` (convenience over [`NoiseStream`]).
pub fn generate(
    spec: &NoiseSpec,
    seed: u64,
    run: u64,
    n_samples: usize,
    block: Option<usize>,
) -> Result<Vec<f64>> {
    let mut s = NoiseStream::new(spec, seed, run, block)?;
    let mut out = vec![0.0; n_samples];
    s.fill(&mut out);
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec() -> NoiseSpec {
        NoiseSpec {
            s0: 2.0,
            f_lo: 1.0,
            f_hi: 500.0,
            fs: 5000.0,
        }
    }

    #[test]
    fn deterministic_and_chunking_independent() {
        let a = generate(&spec(), 7, 3, 100_000, None).unwrap();
        let mut s = NoiseStream::new(&spec(), 7, 3, None).unwrap();
        let mut b = vec![0.0; 100_000];
        let mut i = 0;
        for chunk in [1usize, 17, 4096, 33_333, 100_000] {
            let end = (i + chunk).min(b.len());
            s.fill(&mut b[i..end]);
            i = end;
        }
        s.fill(&mut b[i..]);
        assert_eq!(a, b);
        let c = generate(&spec(), 7, 4, 1000, None).unwrap();
        assert_ne!(a[..1000], c[..]);
    }

    #[test]
    fn sample_variance_matches_s0_times_bandwidth() {
        let sp = spec();
        let x = generate(&sp, 1, 0, 2_000_000, None).unwrap();
        let var = x.iter().map(|v| v * v).sum::<f64>() / x.len() as f64;
        let expect = NoiseStream::new(&sp, 1, 0, None).unwrap().variance();
        // exact variance is s0 * (in-band bins) * df, within one bin of s0 * (f_hi - f_lo)
        assert!((expect / (sp.s0 * (sp.f_hi - sp.f_lo)) - 1.0).abs() < 2e-4);
        // 2e6 samples, correlation time ~ 1/(2 B) = 1 ms = 5 samples: ~4e5 independent,
        // relative std of the variance estimate sqrt(2/4e5) = 2.2e-3; allow 5 sigma.
        assert!((var / expect - 1.0).abs() < 1.2e-2, "{var} {expect}");
    }

    #[test]
    fn invalid_specs_are_refused() {
        let mut s = spec();
        s.f_hi = 3000.0;
        let msg = NoiseStream::new(&s, 0, 0, None)
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert!(msg.contains("Nyquist"), "{msg}");
        let mut s = spec();
        s.f_lo = 600.0;
        assert!(NoiseStream::new(&s, 0, 0, None).is_err());
        assert!(NoiseStream::new(&spec(), 0, 0, Some(1000)).is_err());
    }
}
