//! Criterion benchmarks of the harmonic balance: residual + Jacobian (stuck and stick-slip),
//! one corrector run, Hill's method, and the whole Table 1 continuation (Zhat = 0.055, Omega from
//! 0.02 through both folds to the far end, special points refined).

use criterion::{criterion_group, criterion_main, Criterion};
use qzsfric::cont::RunBranch;
use qzsfric::hb::continuation::Continuation;
use qzsfric::hb::{floquet, ContinuationOptions, Hb1, Side};
use qzsfric::Isolator;
use std::hint::black_box;

fn bench_hb(c: &mut Criterion) {
    let iso = Isolator::paper();
    let wn = iso.omega_n();
    let z = 0.055 * iso.a;
    let hb = Hb1::new(&iso, z).unwrap();
    let d = hb.d();
    for (name, u) in [("stuck", 0.5 * d), ("stickslip", 2.0 * d)] {
        c.bench_function(&format!("hb/residual_jacobian/{name}"), |b| {
            b.iter(|| {
                hb.eval(
                    black_box(z + 0.6 * u),
                    black_box(0.8 * u),
                    0.16 * wn,
                    Side::Auto,
                )
                .unwrap()
            })
        });
    }
    let e = hb
        .eval(z + 0.3 * d, 0.4 * d, 0.16 * wn, Side::Auto)
        .unwrap();
    let a = [[e.jac[0][0], e.jac[0][1]], [e.jac[1][0], e.jac[1][1]]];
    c.bench_function("hb/floquet", |b| {
        b.iter(|| floquet(1.0, iso.c(), black_box(0.16 * wn), black_box(a)))
    });
    let opt = ContinuationOptions::new(0.02 * wn, 0.6 * wn);
    let branch = Continuation::run(hb, &opt).unwrap();
    let cont = Continuation::new(hb, branch.omega_scale).unwrap();
    let p = branch.points[100];
    let t = p.t_out;
    let pred = [
        p.y[0] + 0.05 * t[0],
        p.y[1] + 0.05 * t[1],
        p.y[2] + 0.05 * t[2],
    ];
    c.bench_function("hb/corrector_step", |b| {
        b.iter(|| cont.correct(black_box(pred), t, Side::Auto, 12))
    });
    c.bench_function("hb/continuation_table1_zhat0.055", |b| {
        b.iter(|| Continuation::run(black_box(hb), &opt).unwrap())
    });
}

criterion_group!(benches, bench_hb);
criterion_main!(benches);
