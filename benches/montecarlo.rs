//! Criterion benchmark of Monte Carlo throughput (issue 5): the paper's section 5 campaign
//! (Table 1 isolator, slip force 10 N, white noise 1-500 Hz at S0 = 0.1 g^2/Hz, fs = 5 kHz,
//! Welch 4096/2048), 4 runs of 100 s on one thread, with 1 (one run at a time), 2, 4 and 8 runs
//! interleaved. Simulated seconds per wall second per core = 400 s / time per iteration.

use criterion::{criterion_group, criterion_main, Criterion};
use qzsfric::ode::Options;
use qzsfric::random::montecarlo::{run_chunk_lanes, Campaign};
use qzsfric::random::noise::NoiseSpec;
use qzsfric::Isolator;
use std::sync::atomic::{AtomicBool, AtomicUsize};

fn campaign() -> Campaign {
    Campaign {
        iso: Isolator {
            slip_force: 10.0,
            ..Isolator::paper()
        },
        noise: NoiseSpec {
            s0: 0.1 * 9.81 * 9.81,
            f_lo: 1.0,
            f_hi: 500.0,
            fs: 5000.0,
        },
        duration: 100.0,
        seed: 1,
        nperseg: 4096,
        noverlap: 2048,
        transient: 0.0,
        opts: Options::default(),
    }
}

fn bench_lanes(c: &mut Criterion) {
    let camp = campaign();
    let never = AtomicBool::new(false);
    let r = run_chunk_lanes(&camp, 0, 4, 1, 1, &never, &AtomicUsize::new(0)).unwrap();
    let steps: u64 = r.iter().map(|s| s.accepted + s.rejected).sum();
    eprintln!("4 runs of 100 s: {steps} step attempts");
    let mut g = c.benchmark_group("montecarlo_4x100s_1thread");
    g.sample_size(10);
    for lanes in [1usize, 2, 4, 8] {
        g.bench_function(format!("lanes_{lanes}"), |b| {
            b.iter(|| run_chunk_lanes(&camp, 0, 4, 1, lanes, &never, &AtomicUsize::new(0)).unwrap())
        });
    }
    g.finish();
}

criterion_group!(benches, bench_lanes);
criterion_main!(benches);
