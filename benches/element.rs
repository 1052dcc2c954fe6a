//! Criterion benchmarks of the friction element: Fourier coefficients and their U-derivatives
//! per evaluation, fully stuck and stick-slip, both methods (Table 1 isolator).

use criterion::{criterion_group, criterion_main, Criterion};
use qzsfric::{Element, FourierMethod, Isolator};
use std::hint::black_box;

fn bench_fourier(c: &mut Criterion) {
    let iso = Isolator::paper();
    let e = Element::new(&iso).unwrap();
    let d = e.slip_deflection();
    let cases = [
        ("stuck_series_U_0.1a", 0.1 * iso.a),
        ("stuck_U_0.9d", 0.9 * d),
        ("stickslip_U_1.5d", 1.5 * d),
        ("stickslip_U_5d", 5.0 * d),
        ("stickslip_near_d", d * (1.0 + 1e-5)),
    ];
    for (name, u) in cases {
        for (mname, m) in [
            ("analytic", FourierMethod::Analytic),
            ("quadrature", FourierMethod::Quadrature),
        ] {
            c.bench_function(&format!("fourier/{mname}/{name}"), |b| {
                b.iter(|| e.fourier(black_box(u), m).unwrap())
            });
        }
    }
    c.bench_function("element/new (slip deflection solve)", |b| {
        b.iter(|| Element::new(black_box(&iso)).unwrap())
    });
}

criterion_group!(benches, bench_fourier);
criterion_main!(benches);
