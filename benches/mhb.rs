//! Criterion benchmarks of the multi-harmonic balance: AFT residual + exact Jacobian (stuck and
//! stick-slip, H = 1, 7, 15 odd and H = 7 full), Hill for H = 7, and the whole linear-spring
//! Jenkins curve at H = 7 (the pyHarm comparison of benches/bench_mhb.py).

use criterion::{criterion_group, criterion_main, Criterion};
use qzsfric::cont::RunBranch;
use qzsfric::mhb::continuation::{MhbContinuation, MhbOptions};
use qzsfric::mhb::{default_samples, hill_floquet, Layout, Mhb};
use qzsfric::Isolator;
use std::hint::black_box;

fn bench_mhb(c: &mut Criterion) {
    let iso = Isolator::paper();
    let wn = iso.omega_n();
    let z = 0.055 * iso.a;
    for (hname, lay) in [
        ("odd1", Layout::odd(1).unwrap()),
        ("odd7", Layout::odd(7).unwrap()),
        ("odd15", Layout::odd(15).unwrap()),
        ("full7", Layout::full(7).unwrap()),
    ] {
        let n = default_samples(lay.max_order());
        let mhb = Mhb::new(&iso, z, lay.clone(), n).unwrap();
        let d = mhb.d();
        for (name, u) in [("stuck", 0.5 * d), ("stickslip", 2.0 * d)] {
            let mut q = vec![0.0; lay.len()];
            let i1 = lay.sin_index(1).unwrap();
            q[i1] = z + 0.6 * u;
            q[i1 + 1] = 0.8 * u;
            if let Some(i3) = lay.sin_index(3) {
                q[i3] = 0.02 * u;
            }
            c.bench_function(&format!("mhb/residual_jacobian/{hname}_N{n}/{name}"), |b| {
                b.iter(|| mhb.eval(black_box(&q), 0.16 * wn).unwrap())
            });
        }
    }
    let lay = Layout::full(7).unwrap();
    let mhb = Mhb::new(&iso, z, lay.clone(), 256).unwrap();
    let mut q = vec![0.0; lay.len()];
    q[1] = z + 1.2 * mhb.d();
    q[2] = 0.8 * mhb.d();
    let e = mhb.eval(&q, 0.16 * wn).unwrap();
    c.bench_function("mhb/hill/full7", |b| {
        b.iter(|| hill_floquet(&lay, black_box(&e.jac), 1.0, iso.c(), 0.16 * wn).unwrap())
    });
    let lin = Isolator {
        kh: 0.0,
        ..Isolator::paper()
    };
    let wl = lin.omega_n();
    let mut g = c.benchmark_group("mhb/curve");
    g.sample_size(10);
    g.bench_function("linear_jenkins_H7_Z2mm", |b| {
        b.iter(|| {
            let mhb = Mhb::new(&lin, 2e-3, Layout::odd(7).unwrap(), default_samples(7)).unwrap();
            MhbContinuation::run(mhb, &MhbOptions::new(0.5 * wl, 2.0 * wl)).unwrap()
        })
    });
    g.finish();
}

criterion_group!(benches, bench_mhb);
criterion_main!(benches);
