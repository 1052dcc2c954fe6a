//! Criterion benchmarks of the time integration (Table 1 isolator, slip force 10 N):
//! 100 s of band-limited random base acceleration at fs = 5 kHz (goal: <= 0.04 s per run, i.e.
//! < 80 ns per accepted step), the same with the summary observer, one Dormand-Prince step,
//! and the paper's stepped-sine sweep 3 -> 50 -> 3 rad/s at Zhat = 0.055 (goal <= 0.1 s).

use criterion::{criterion_group, criterion_main, Criterion};
use qzsfric::ode::{
    self, dopri, driver::NoObserver, Excitation, InitialState, Integrator, Method, Options,
    SweepOptions,
};
use qzsfric::Isolator;
use std::hint::black_box;

/// Band-limited Gaussian-like noise: a seeded xorshift generator, sum of 4 uniforms per sample,
/// then a 2nd-order low-pass (500 Hz) and a DC-blocking high-pass (1 Hz); scaled to an RMS of
/// sqrt(S0 * 499 Hz) with S0 = 0.1 g^2/Hz (the paper's section 5 level).
fn noise(n: usize, fs: f64) -> Vec<f64> {
    noise_seeded(n, fs, 0)
}

fn noise_seeded(n: usize, fs: f64, seed: u64) -> Vec<f64> {
    let mut s: u64 = 0x9E37_79B9_7F4A_7C15 ^ seed.wrapping_mul(0xD1B5_4A32_D192_ED03);
    let mut uni = || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    let w = 2.0 * std::f64::consts::PI * 500.0 / fs;
    let (k, q) = ((w / 2.0).tan(), std::f64::consts::FRAC_1_SQRT_2);
    let norm = 1.0 / (1.0 + k / q + k * k);
    let (b0, b1, b2) = (k * k * norm, 2.0 * k * k * norm, k * k * norm);
    let (a1, a2) = (2.0 * (k * k - 1.0) * norm, (1.0 - k / q + k * k) * norm);
    let (mut x1, mut x2, mut y1, mut y2) = (0.0, 0.0, 0.0, 0.0);
    let r = (-2.0 * std::f64::consts::PI * 1.0 / fs).exp();
    let (mut hp_x, mut hp_y) = (0.0, 0.0);
    let mut out: Vec<f64> = (0..n)
        .map(|_| {
            let x = uni() + uni() + uni() + uni();
            let y = b0 * x + b1 * x1 + b2 * x2 - a1 * y1 - a2 * y2;
            (x2, x1, y2, y1) = (x1, x, y1, y);
            let h = y - hp_x + r * hp_y;
            hp_x = y;
            hp_y = h;
            h
        })
        .collect();
    let rms = (out.iter().map(|v| v * v).sum::<f64>() / n as f64).sqrt();
    let target = (0.1 * 9.81f64.powi(2) * 499.0).sqrt();
    for v in &mut out {
        *v *= target / rms;
    }
    out
}

fn bench_random(c: &mut Criterion) {
    let fs = 5000.0;
    let acc = noise(500_001, fs);
    let iso = Isolator::paper();
    let exc = Excitation::sampled(acc, fs).unwrap();
    let opts = Options::default();
    // Steps per run, for ns/step.
    let mut it = Integrator::new(&iso, exc.clone(), opts, InitialState::default()).unwrap();
    it.advance(100.0, &mut NoObserver).unwrap();
    eprintln!("random 100 s: {:?}", it.stats());
    let mut g = c.benchmark_group("ode_random_100s_5kHz");
    g.sample_size(10);
    g.bench_function("integrate_only", |b| {
        b.iter(|| {
            let mut it = Integrator::new(&iso, exc.clone(), opts, InitialState::default()).unwrap();
            it.advance(black_box(100.0), &mut NoObserver).unwrap();
            it.stats().accepted
        })
    });
    // Four independent 100 s runs (four noise records) interleaved on one thread, as Monte
    // Carlo does: the time per iteration / 4 is the cost of one run.
    let excs: Vec<Excitation> = (0..4u64)
        .map(|i| Excitation::sampled(noise_seeded(500_001, fs, i + 1), fs).unwrap())
        .collect();
    let model = ode::model::Model::new(&iso).unwrap();
    g.bench_function("integrate_only_4_runs_interleaved", |b| {
        b.iter(|| {
            let mut its: Vec<Integrator> = excs
                .iter()
                .map(|e| Integrator::new(&iso, e.clone(), opts, InitialState::default()).unwrap())
                .collect();
            let stops: Vec<f64> = its.iter().map(|i| i.start(100.0).unwrap()).collect();
            let mut att = [ode::Attempt::default(); 4];
            let mut out = [dopri::EMPTY; 4];
            let mut active = [true; 4];
            while active.iter().any(|&a| a) {
                for l in 0..4 {
                    if active[l] {
                        active[l] = its[l].begin(stops[l], &mut att[l]).unwrap();
                    }
                }
                ode::compute_lanes(&model, opts.rtol, opts.atol, &att, &mut out);
                for l in 0..4 {
                    if active[l] {
                        its[l].finish(&att[l], &out[l], &mut NoObserver).unwrap();
                    }
                }
            }
            its.iter().map(|i| i.stats().accepted).sum::<u64>()
        })
    });
    // The same four runs through simulate_many in summary mode (one thread): the
    // integration above plus the statistics of every step and sample.
    g.bench_function("summary_4_runs_interleaved", |b| {
        b.iter(|| {
            ode::many::simulate_many(
                &iso,
                excs.clone(),
                black_box(100.0),
                None,
                ode::many::Keep::Summary {
                    t_stat: 0.0,
                    harmonic_cycles: 1.0,
                },
                opts,
                InitialState::default(),
                1,
                4,
                &|| Ok(()),
            )
            .unwrap()
            .len()
        })
    });
    g.bench_function("summary", |b| {
        b.iter(|| {
            ode::simulate_summary(
                &iso,
                exc.clone(),
                black_box(100.0),
                None,
                0.0,
                1.0,
                opts,
                InitialState::default(),
                || Ok(()),
            )
            .unwrap()
        })
    });
    g.finish();
}

fn bench_step(c: &mut Criterion) {
    let iso = Isolator::paper();
    let m = ode::model::Model::new(&iso).unwrap();
    let mut f = |t: f64, y: &dopri::State| [y[1], m.accel(y[1], m.g(y[0]), 3.0 * t)];
    let y = [0.01, 0.1];
    let k1 = f(0.0, &y);
    c.bench_function("dopri_step (one step, stick RHS)", |b| {
        b.iter(|| {
            dopri::step(
                &mut f,
                0.0,
                black_box(&y),
                &k1,
                black_box(1e-4),
                1e-8,
                1e-12,
            )
        })
    });
}

fn bench_sweep(c: &mut Criterion) {
    let iso = Isolator::paper();
    let up: Vec<f64> = (30..=500).map(|i| i as f64 / 10.0).collect();
    let omegas: Vec<f64> = up.iter().chain(up.iter().rev().skip(1)).copied().collect();
    let z = 0.055 * iso.a;
    let mut g = c.benchmark_group("stepped_sine_paper_Zhat_0.055");
    g.sample_size(10);
    for (method, rtol) in [
        (Method::Auto, 1e-8),
        (Method::Dopri5, 1e-8),
        (Method::Auto, 1e-6),
    ] {
        let so = SweepOptions {
            ode: Options {
                rtol,
                method,
                ..Options::default()
            },
            ..SweepOptions::default()
        };
        let r = ode::stepped_sine(&iso, z, &omegas, &so, || Ok(())).unwrap();
        eprintln!("sweep {method:?} rtol {rtol}: {:?}", r.stats);
        g.bench_function(format!("{method:?}_rtol_{rtol:e}"), |b| {
            b.iter(|| ode::stepped_sine(&iso, z, black_box(&omegas), &so, || Ok(())).unwrap())
        });
    }
    g.finish();
}

/// Four independent steps of the sampled-forcing right-hand side: one at a time against
/// interleaved ([`ode::compute_lanes`]), the latency-hiding that Monte Carlo relies on.
fn bench_lanes(c: &mut Criterion) {
    let iso = Isolator::paper();
    let fs = 5000.0;
    let acc: Vec<f64> = (0..64).map(|k| (k as f64 * 0.7).sin()).collect();
    let exc = Excitation::sampled(acc, fs).unwrap();
    let opts = Options::default();
    let m = ode::model::Model::new(&iso).unwrap();
    let mut atts = [ode::Attempt::default(); 4];
    for (l, a) in atts.iter_mut().enumerate() {
        let init = InitialState {
            u: 1e-3 * (l as f64 + 1.0),
            v: 0.01 * l as f64,
            w: 0.0,
        };
        let mut it = Integrator::new(&iso, exc.clone(), opts, init).unwrap();
        assert!(it.begin(it.start(0.01).unwrap(), a).unwrap());
    }
    let mut out = [dopri::EMPTY; 4];
    let mut g = c.benchmark_group("four_steps");
    g.bench_function("one_at_a_time", |b| {
        b.iter(|| {
            for l in 0..4 {
                ode::compute_lanes::<1>(
                    &m,
                    opts.rtol,
                    opts.atol,
                    black_box(&[atts[l]]),
                    (&mut out[l..l + 1]).try_into().unwrap(),
                );
            }
            out[3].err
        })
    });
    g.bench_function("interleaved_4", |b| {
        b.iter(|| {
            ode::compute_lanes::<4>(&m, opts.rtol, opts.atol, black_box(&atts), &mut out);
            out[3].err
        })
    });
    g.bench_function("interleaved_2x2", |b| {
        b.iter(|| {
            for l in [0, 2] {
                ode::compute_lanes::<2>(
                    &m,
                    opts.rtol,
                    opts.atol,
                    black_box((&atts[l..l + 2]).try_into().unwrap()),
                    (&mut out[l..l + 2]).try_into().unwrap(),
                );
            }
            out[3].err
        })
    });
    g.finish();
}

criterion_group!(benches, bench_lanes, bench_step, bench_random, bench_sweep);
criterion_main!(benches);
