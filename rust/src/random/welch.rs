//! Streaming Welch PSD estimate, identical to `scipy.signal.welch(x, fs, window="hann",
//! nperseg, noverlap, detrend="constant", scaling="density", return_onesided=True)` but fed
//! sample by sample, so a run of any length needs O(nperseg) memory.
//!
//! Each full segment (hop `nperseg - noverlap`) has its mean removed, is multiplied by the
//! periodic Hann window `w`, transformed, and `|X_k|^2 * 2 / (fs * sum w^2)` is accumulated
//! (DC and, for even `nperseg`, Nyquist not doubled). The estimate is the mean over segments.
//! Samples after the last full segment are not used (as in scipy).

use std::f64::consts::PI;
use std::sync::Arc;

use num_complex::Complex64;
use realfft::{RealFftPlanner, RealToComplex};

use crate::error::{invalid, positive, Result};

/// Accumulates a Welch PSD and running moments (mean, mean square) of the samples pushed.
pub struct Welch {
    nperseg: usize,
    hop: usize,
    fs: f64,
    fft: Arc<dyn RealToComplex<f64>>,
    window: Vec<f64>,
    scale: f64,
    /// Circular buffer of the last `nperseg` samples.
    buf: Vec<f64>,
    head: usize,
    filled: usize,
    since_last: usize,
    seg: Vec<f64>,
    spec: Vec<Complex64>,
    scratch: Vec<Complex64>,
    sum: Vec<f64>,
    segments: usize,
    n: u64,
    s1: f64,
    s2: f64,
}

impl Welch {
    /// `nperseg` >= 8 samples per segment, `0 <= noverlap < nperseg`, sampling rate `fs` [Hz].
    pub fn new(nperseg: usize, noverlap: usize, fs: f64) -> Result<Self> {
        if !(8..=(1 << 24)).contains(&nperseg) {
            return invalid("nperseg", nperseg as f64, "8 <= nperseg <= 2^24 samples");
        }
        if noverlap >= nperseg {
            return invalid("noverlap", noverlap as f64, "0 <= noverlap < nperseg");
        }
        positive("fs", fs, "0 < fs < inf [Hz]")?;
        let mut planner = RealFftPlanner::<f64>::new();
        let fft = planner.plan_fft_forward(nperseg);
        // periodic Hann (scipy.signal.get_window("hann", n), fftbins=True)
        let window: Vec<f64> = (0..nperseg)
            .map(|k| 0.5 - 0.5 * (2.0 * PI * k as f64 / nperseg as f64).cos())
            .collect();
        let wss: f64 = window.iter().map(|w| w * w).sum();
        Ok(Welch {
            nperseg,
            hop: nperseg - noverlap,
            fs,
            seg: fft.make_input_vec(),
            spec: fft.make_output_vec(),
            scratch: fft.make_scratch_vec(),
            fft,
            window,
            scale: 1.0 / (fs * wss),
            buf: vec![0.0; nperseg],
            head: 0,
            filled: 0,
            since_last: 0,
            sum: vec![0.0; nperseg / 2 + 1],
            segments: 0,
            n: 0,
            s1: 0.0,
            s2: 0.0,
        })
    }

    /// Pushes one sample.
    #[inline]
    pub fn push(&mut self, x: f64) {
        self.buf[self.head] = x;
        self.head = (self.head + 1) % self.nperseg;
        self.n += 1;
        self.s1 += x;
        self.s2 += x * x;
        if self.filled < self.nperseg {
            self.filled += 1;
            if self.filled == self.nperseg {
                self.segment();
                self.since_last = 0;
            }
            return;
        }
        self.since_last += 1;
        if self.since_last == self.hop {
            self.segment();
            self.since_last = 0;
        }
    }

    /// Pushes a slice of samples.
    pub fn extend(&mut self, xs: &[f64]) {
        for &x in xs {
            self.push(x);
        }
    }

    fn segment(&mut self) {
        let n = self.nperseg;
        // oldest sample is at head
        let mut mean = 0.0;
        for i in 0..n {
            let v = self.buf[(self.head + i) % n];
            self.seg[i] = v;
            mean += v;
        }
        mean /= n as f64;
        for (s, w) in self.seg.iter_mut().zip(&self.window) {
            *s = (*s - mean) * w;
        }
        let _ = self
            .fft
            .process_with_scratch(&mut self.seg, &mut self.spec, &mut self.scratch);
        let last = self.sum.len() - 1;
        for (k, (acc, c)) in self.sum.iter_mut().zip(&self.spec).enumerate() {
            let double = !(k == 0 || (k == last && n % 2 == 0));
            *acc += c.norm_sqr() * self.scale * if double { 2.0 } else { 1.0 };
        }
        self.segments += 1;
    }

    /// Number of full segments averaged so far.
    pub fn segments(&self) -> usize {
        self.segments
    }

    /// Frequencies of the estimate [Hz].
    pub fn frequencies(&self) -> Vec<f64> {
        let df = self.fs / self.nperseg as f64;
        (0..self.sum.len()).map(|k| k as f64 * df).collect()
    }

    /// The Welch PSD (mean over segments) [(unit)^2/Hz]; all zeros before the first segment.
    pub fn psd(&self) -> Vec<f64> {
        let m = self.segments.max(1) as f64;
        self.sum.iter().map(|v| v / m).collect()
    }

    /// Samples pushed, their mean and their root mean square.
    pub fn moments(&self) -> (u64, f64, f64) {
        let n = self.n.max(1) as f64;
        (self.n, self.s1 / n, (self.s2 / n).sqrt())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sine_power_is_recovered() {
        // A sine of amplitude A has power A^2/2; integrating the one-sided density over the
        // peak recovers it (Hann: the peak spreads over 3 bins, all of it inside +-4 bins).
        let fs = 1000.0;
        let f0 = 125.0; // on a bin
        let amp = 3.0;
        let mut w = Welch::new(256, 128, fs).unwrap();
        for i in 0..100_000 {
            w.push(amp * (2.0 * PI * f0 * i as f64 / fs).sin());
        }
        let p = w.psd();
        let df = fs / 256.0;
        let k0 = (f0 / df) as usize;
        let power: f64 = p[k0 - 4..=k0 + 4].iter().sum::<f64>() * df;
        assert!((power / (amp * amp / 2.0) - 1.0).abs() < 1e-12, "{power}");
        let (_, mean, rms) = w.moments();
        assert!(mean.abs() < 1e-3 && (rms / (amp / 2f64.sqrt()) - 1.0).abs() < 1e-3);
    }

    #[test]
    fn bad_arguments() {
        assert!(Welch::new(4, 0, 1.0).is_err());
        assert!(Welch::new(64, 64, 1.0).is_err());
        assert!(Welch::new(64, 0, f64::NAN).is_err());
    }
}
