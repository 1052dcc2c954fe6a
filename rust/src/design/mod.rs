//! Design studies: the metrics of one frequency response (computed here, in ONE place, from the
//! continued single-harmonic branch and its refined special points), their parameter
//! sensitivities by the implicit-function theorem, and maps of many designs over rayon.
//!
//! A metric is a quantity `Q(x, p)` (T_abs, T_rel, U, omega or the dissipated energy) at a point
//! `x = (Xs, Xc, omega)` of the branch that is pinned by the harmonic-balance residual
//! `R(x, p) = 0` (two equations) and one extra condition `h(x, p) = 0`:
//!
//! | point | condition `h` |
//! |---|---|
//! | smooth fold | `det dR/d(Xs, Xc) = 0` |
//! | smooth peak of `T_abs` (of `U`) | `grad Q . t = 0`, `t = r1 x r2` the branch tangent |
//! | slip kink (slip onset/end, non-smooth fold or peak) | `U - d(p) = 0` |
//! | isolation onset | `|X|^2 / Z^2 - 1 = 0` |
//! | window edge | `omega - w_min = 0` |
//!
//! Then `dx/dp = -[dR/dx; dh/dx]^-1 [dR/dp; dh/dp]` and `dQ/dp = grad Q . dx/dp + dQ/dp|_x`.
//! Every derivative in this is exact (see [`sens`]): one evaluation of `(R, h, Q)` on dual
//! numbers in the directions `(Xs, Xc, omega)` and the eight parameters, with the element's
//! coefficients carrying their analytic parameter derivatives and second U-derivatives
//! ([`crate::model::jet`]), so `dh/dx` (second derivatives of R at folds and peaks), `dR/dp`,
//! `dd/dp` and `dQ/dp|_x` come out together. At a slip kink the stuck side's residual (the
//! frictionless element) is used: along `U = d` the two one-sided linearisations agree (the
//! jump of `df_c/dU` times `dU = dd` cancels the slip side's `df_c/dp`). The metrics are
//! one-sided where their defining point changes kind under a parameter change (a peak moving
//! from the kink to a smooth maximum, the isolation onset jumping between crossings or to a
//! fold, a fold appearing or vanishing); the gradient there is the one of the kind found.

mod sens;

use crate::cont::RunBranch;
use rayon::prelude::*;
use std::f64::consts::PI;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use crate::cont::{SpecialKind, MARGINAL_TOL};
use crate::error::{invalid, QzsError, Result};
use crate::hb::{Branch, Continuation, ContinuationOptions, Hb1, Side, SpecialPoint};
use crate::mhb::aft::{Layout, Mhb};
use crate::mhb::continuation::{MhbBranch, MhbContinuation};
use crate::model::params::Isolator;

/// The metrics, in the order of every metric array.
pub const METRIC_NAMES: [&str; 12] = [
    "peak_T_abs",
    "omega_peak_T_abs",
    "peak_T_rel",
    "omega_peak_T_rel",
    "jump_down",
    "jump_up",
    "slip_onset",
    "slip_end",
    "isolation_onset",
    "stroke",
    "energy_at_peak",
    "slips",
];
pub const N_METRICS: usize = METRIC_NAMES.len();

/// The parameters a sensitivity is taken with respect to, in this order:
/// the seven isolator fields and the base amplitude Z.
pub const PARAM_NAMES: [&str; 8] = ["m", "kv", "kh", "a", "L0", "slip_force", "zeta", "Z"];
pub const N_PARAMS: usize = PARAM_NAMES.len();

/// The branch as the metrics read it (what `qf.frf` returns per point).
pub struct View<'a> {
    pub omega: &'a [f64],
    pub xs: &'a [f64],
    pub xc: &'a [f64],
    pub u: &'a [f64],
    pub stable: &'a [bool],
    pub stuck: &'a [bool],
    pub special: &'a [SpecialPoint],
}

/// What the metrics need of the harmonic balance a branch was computed with: the
/// single-harmonic closed form ([`Hb1`]) or the multi-harmonic AFT balance ([`MhbMetrics`]).
/// The branch's `xs`, `xc` are the first-harmonic coefficients of x and `u` the first-harmonic
/// amplitude of u in both.
pub trait Balance {
    fn isolator(&self) -> &Isolator;
    /// Base amplitude Z [m].
    fn z(&self) -> f64;
    /// Slip deflection d [m] (read only with a finite slip force).
    fn slip_deflection(&self) -> f64;
    /// The single-harmonic balance (energy and sensitivities are defined for it only).
    fn single_harmonic(&self) -> bool;
    /// The point where T_abs = 1 between branch points `i` and `j = i + 1` of `v`, from the
    /// guess at the fraction `s` of the interval: ((Xs, Xc, omega), U), None when Newton fails.
    fn solve_iso(&self, v: &View, i: usize, s: f64) -> Option<([f64; 3], f64)>;
}

impl Balance for Hb1 {
    fn isolator(&self) -> &Isolator {
        Hb1::isolator(self)
    }
    fn z(&self) -> f64 {
        Hb1::z(self)
    }
    fn slip_deflection(&self) -> f64 {
        self.element().slip_deflection()
    }
    fn single_harmonic(&self) -> bool {
        true
    }
    fn solve_iso(&self, v: &View, i: usize, s: f64) -> Option<([f64; 3], f64)> {
        let j = i + 1;
        let guess = [
            v.xs[i] + s * (v.xs[j] - v.xs[i]),
            v.xc[i] + s * (v.xc[j] - v.xc[i]),
            v.omega[i] + s * (v.omega[j] - v.omega[i]),
        ];
        let x = solve_iso(self, guess)?;
        Some((x, self.rel_amplitude(x[0], x[1])))
    }
}

/// The multi-harmonic balance of a branch with the coefficients of its points (row-major,
/// `points x mhb.len()`, layout order), for the T_abs = 1 crossings of the isolation onset.
pub struct MhbMetrics<'a> {
    pub mhb: &'a Mhb,
    pub q: &'a [f64],
}

impl Balance for MhbMetrics<'_> {
    fn isolator(&self) -> &Isolator {
        self.mhb.isolator()
    }
    fn z(&self) -> f64 {
        self.mhb.z()
    }
    fn slip_deflection(&self) -> f64 {
        self.mhb.d()
    }
    fn single_harmonic(&self) -> bool {
        false
    }
    /// Newton on `[R / (kv Z); |X1|^2 / Z^2 - 1] = 0` in (q, omega) from the linear
    /// interpolation of the two points' coefficients.
    fn solve_iso(&self, v: &View, i: usize, s: f64) -> Option<([f64; 3], f64)> {
        let n = self.mhb.len();
        let i1 = self.mhb.layout().sin_index(1)?;
        let (a, b) = (
            &self.q[i * n..(i + 1) * n],
            &self.q[(i + 1) * n..(i + 2) * n],
        );
        let mut q: Vec<f64> = (0..n).map(|k| a[k] + s * (b[k] - a[k])).collect();
        let mut w = v.omega[i] + s * (v.omega[i + 1] - v.omega[i]);
        let z = self.mhb.z();
        let scale = self.mhb.isolator().kv * z;
        let mut best = (f64::INFINITY, (q.clone(), w));
        for _ in 0..30 {
            let e = self.mhb.eval(&q, w).ok()?;
            let mut f = nalgebra::DVector::zeros(n + 1);
            let mut m = nalgebra::DMatrix::zeros(n + 1, n + 1);
            for r in 0..n {
                f[r] = -e.r[r] / scale;
                for k in 0..=n {
                    m[(r, k)] = e.jac[(r, k)] / scale;
                }
            }
            let (xs, xc) = (q[i1], q[i1 + 1]);
            f[n] = -((xs * xs + xc * xc) / (z * z) - 1.0);
            m[(n, i1)] = 2.0 * xs / (z * z);
            m[(n, i1 + 1)] = 2.0 * xc / (z * z);
            let dx = m.lu().solve(&f)?;
            let res = f.amax();
            if res < best.0 {
                best = (res, (q.clone(), w));
            }
            for k in 0..n {
                q[k] += dx[k];
            }
            w += dx[n];
            let qn = q.iter().fold(z, |acc, v| acc.max(v.abs()));
            let small = (0..n).all(|k| dx[k].abs() <= 1e-14 * qn) && dx[n].abs() <= 1e-14 * w.abs();
            if !(w.is_finite() && w > 0.0) {
                return None;
            }
            if small && res < 1e-10 {
                let (xs, xc) = (q[i1], q[i1 + 1]);
                return Some(([xs, xc, w], (xs - z).hypot(xc)));
            }
        }
        let (q, w) = converged_at_noise(best)?;
        let (xs, xc) = (q[i1], q[i1 + 1]);
        Some(([xs, xc, w], (xs - z).hypot(xc)))
    }
}

/// Metrics of one design, with their sensitivities (NaN where there are none).
#[derive(Debug, Clone)]
pub struct Metrics {
    pub values: [f64; N_METRICS],
    /// d metric / d parameter, `[metric][param]` (filled only when asked for).
    pub gradients: Option<[[f64; N_PARAMS]; N_METRICS]>,
}

/// The extra condition pinning a metric's point.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Cond {
    Fold,
    PeakAbs,
    PeakU,
    Kink,
    Iso,
    Edge(f64),
}

/// The quantity a metric reads at its point.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Qty {
    TAbs,
    TRel,
    U,
    Omega,
    Energy,
}

#[derive(Debug, Clone, Copy)]
struct Cand {
    x: [f64; 3],
    u: f64,
    cond: Option<Cond>,
}

impl Cand {
    /// A special point, pinned by its condition when refined.
    fn special(s: &SpecialPoint) -> Cand {
        let (x, cond) = ([s.xs, s.xc, s.omega], special_cond(s));
        Cand { x, u: s.u, cond }
    }

    /// Point `k` of the branch `v`, pinned by `cond`.
    fn point(v: &View, k: usize, cond: Option<Cond>) -> Cand {
        let x = [v.xs[k], v.xc[k], v.omega[k]];
        Cand { x, u: v.u[k], cond }
    }
}

fn special_cond(s: &SpecialPoint) -> Option<Cond> {
    if !s.refined {
        return None;
    }
    match (s.kind, s.smooth) {
        (SpecialKind::SlipOnset | SpecialKind::SlipEnd, _) => Some(Cond::Kink),
        (_, false) => Some(Cond::Kink),
        (SpecialKind::FoldJumpDown | SpecialKind::FoldJumpUp, true) => Some(Cond::Fold),
        (SpecialKind::PeakTAbs, true) => Some(Cond::PeakAbs),
        (SpecialKind::PeakTRel, true) => Some(Cond::PeakU),
        _ => None,
    }
}

/// A special kind from its name (as `SpecialKind::name` writes it).
pub fn special_kind(name: &str) -> Option<SpecialKind> {
    use SpecialKind::*;
    [
        FoldJumpDown,
        FoldJumpUp,
        SlipOnset,
        SlipEnd,
        StabilityLoss,
        StabilityGain,
        PeakTAbs,
        PeakTRel,
        Corner,
    ]
    .into_iter()
    .find(|k| k.name() == name)
}

fn params_of(iso: &Isolator, z: f64) -> [f64; N_PARAMS] {
    [
        iso.m,
        iso.kv,
        iso.kh,
        iso.a,
        iso.l0,
        iso.slip_force,
        iso.zeta,
        z,
    ]
}

/// The isolator with the parameters `p` (the static load and payload mismatch of `base`, which
/// the single-harmonic balance does not read) and Z.
fn iso_of(p: &[f64; N_PARAMS], base: &Isolator) -> Result<(Isolator, f64)> {
    let (sl, pm) = (base.static_load, base.payload_mismatch);
    let iso = Isolator::new(p[0], p[1], p[2], p[3], p[4], p[5], p[6], sl, pm)?;
    Ok((iso, p[7]))
}

/// The metrics of one branch (see the module doc and `qf.design_map` for the definitions).
pub fn metrics(hb: &dyn Balance, window: (f64, f64), v: &View, gradients: bool) -> Result<Metrics> {
    if gradients && !hb.single_harmonic() {
        return invalid(
            "gradients",
            1.0,
            "false with harmonics > 1 (sensitivities of the single-harmonic balance only)",
        );
    }
    // The branch starts at w_min up to the rounding of the continuation's omega scaling
    // (w_min / ws * ws, +-1 ulp): that first point is the window edge, whichever side of
    // w_min it fell on (else it drops out of the window or loses its edge condition).
    let window = match v.omega.first() {
        Some(&o) if (o - window.0).abs() <= 4.0 * f64::EPSILON * window.0.abs() => (o, window.1),
        _ => window,
    };
    let (w0, w1) = window;
    let z = hb.z();
    let n = v.omega.len();
    let inw = |w: f64| w >= w0 && w <= w1;
    let tabs = |x: &[f64; 3]| x[0].hypot(x[1]) / z;
    let nan = f64::NAN;
    // candidates on the stable part of the branch in the window: special points first (they
    // carry their defining condition), then branch points (replacing only when strictly larger)
    let mut cands: Vec<Cand> = Vec::new();
    for s in v.special {
        let i = s.index.min(n.saturating_sub(1));
        let j = (s.index + 1).min(n.saturating_sub(1));
        if n > 0 && inw(s.omega) && (v.stable[i] || v.stable[j]) {
            cands.push(Cand::special(s));
        }
    }
    for i in 0..n {
        if v.stable[i] && inw(v.omega[i]) {
            let edge = (v.omega[i] == w0).then_some(Cond::Edge(w0));
            cands.push(Cand::point(v, i, edge));
        }
    }
    let pk_abs = argmax(&cands, |c| tabs(&c.x));
    let pk_rel = argmax(&cands, |c| c.u);
    // folds seen by sweeps: the first jump-down in branch order (an upward sweep starts on the
    // branch at w_min), the last jump-up (a downward sweep follows the branch back from w_max)
    let fold = |kind: SpecialKind, first: bool| -> Option<Cand> {
        let mut it = v
            .special
            .iter()
            .filter(|s| s.kind == kind && inw(s.omega))
            .map(Cand::special);
        if first {
            it.next()
        } else {
            it.next_back()
        }
    };
    let jd = fold(SpecialKind::FoldJumpDown, true);
    let ju = fold(SpecialKind::FoldJumpUp, false);
    let (sl_lo, sl_hi) = slip_extent(v);
    let iso_on = isolation_onset(hb, window, v, &cands)?;
    let slips = (0..n).any(|i| v.stable[i] && inw(v.omega[i]) && !v.stuck[i]);

    let iso = *hb.isolator();
    let single = hb.single_harmonic();
    let energy = |c: &Cand| -> f64 {
        if !single {
            return nan; // the formula is the single-harmonic one
        }
        let fr = if iso.slip_force.is_finite() {
            4.0 * iso.slip_force * (c.u - hb.slip_deflection()).max(0.0)
        } else {
            0.0
        };
        PI * iso.c() * c.x[2] * c.u * c.u + fr
    };
    let slots: [(Option<Cand>, Qty, f64); N_METRICS] = [
        (pk_abs, Qty::TAbs, pk_abs.map_or(nan, |c| tabs(&c.x))),
        (pk_abs, Qty::Omega, pk_abs.map_or(nan, |c| c.x[2])),
        (pk_rel, Qty::TRel, pk_rel.map_or(nan, |c| c.u / z)),
        (pk_rel, Qty::Omega, pk_rel.map_or(nan, |c| c.x[2])),
        (jd, Qty::Omega, jd.map_or(nan, |c| c.x[2])),
        (ju, Qty::Omega, ju.map_or(nan, |c| c.x[2])),
        (sl_lo, Qty::Omega, sl_lo.map_or(nan, |c| c.x[2])),
        (sl_hi, Qty::Omega, sl_hi.map_or(nan, |c| c.x[2])),
        (iso_on.0, Qty::Omega, iso_on.1),
        (pk_rel, Qty::U, pk_rel.map_or(nan, |c| c.u)),
        (pk_abs, Qty::Energy, pk_abs.map_or(nan, |c| energy(&c))),
        (None, Qty::Omega, if slips { 1.0 } else { 0.0 }),
    ];
    let mut values = [nan; N_METRICS];
    for (k, s) in slots.iter().enumerate() {
        values[k] = s.2;
    }
    let gradients = if gradients {
        let p0 = params_of(&iso, z);
        let mut g = [[nan; N_PARAMS]; N_METRICS];
        for (k, (c, q, val)) in slots.iter().enumerate() {
            if k == N_METRICS - 1 || !val.is_finite() {
                continue; // slips is a flag
            }
            if let Some(c) = c {
                if let Some(cond) = c.cond {
                    g[k] = sens::sensitivity(&p0, &iso, c.x, cond, *q).unwrap_or([nan; N_PARAMS]);
                }
            }
        }
        Some(g)
    } else {
        None
    };
    Ok(Metrics { values, gradients })
}

/// The first of `cands` with the largest `key` (None when there is none).
/// The candidate with the largest `key`; of two whose keys agree to rounding (1e-12
/// relative), the one with a defining condition (e.g. a fold that the branch also reports as
/// a stability change at an omega a few ulps away: the copy without a condition would have
/// NaN sensitivities), else the first.
fn argmax(cands: &[Cand], key: impl Fn(&Cand) -> f64) -> Option<Cand> {
    let mut best: Option<Cand> = None;
    for c in cands {
        let better = best.is_none_or(|b| {
            let (kc, kb) = (key(c), key(&b));
            let tie = (kc - kb).abs() <= 1e-12 * kc.abs().max(kb.abs());
            if tie && b.cond.is_some() != c.cond.is_some() {
                c.cond.is_some()
            } else {
                kc > kb
            }
        });
        if better {
            best = Some(*c);
        }
    }
    best
}

/// Lowest and highest omega of the stick-slip stretches of the branch (each closed at a branch
/// end when open there; folds inside a stretch count), as in `FRF.slip_extents`.
fn slip_extent(v: &View) -> (Option<Cand>, Option<Cand>) {
    let n = v.omega.len();
    if n == 0 {
        return (None, None);
    }
    let end = |k: usize| Cand::point(v, k, None);
    let sp = Cand::special;
    // (candidate, branch index) of the stretch ends
    let mut stretches: Vec<((Cand, usize), (Cand, usize))> = Vec::new();
    let mut start = if !v.stuck[0] { Some((end(0), 0)) } else { None };
    for s in v.special {
        match s.kind {
            SpecialKind::SlipOnset => start = Some((sp(s), s.index)),
            SpecialKind::SlipEnd => {
                if let Some(a) = start.take() {
                    stretches.push((a, (sp(s), s.index)));
                }
            }
            _ => {}
        }
    }
    if let Some(a) = start {
        stretches.push((a, (end(n - 1), n - 1)));
    }
    let mut pts = Vec::new();
    for (a, b) in &stretches {
        pts.extend([a.0, b.0]);
        for f in v.special {
            if matches!(f.kind, SpecialKind::FoldJumpDown | SpecialKind::FoldJumpUp)
                && a.1 <= f.index
                && f.index <= b.1
            {
                pts.push(sp(f));
            }
        }
    }
    (argmax(&pts, |p| -p.x[2]), argmax(&pts, |p| p.x[2]))
}

/// The lowest omega above which T_abs < 1 on every stable stretch of the branch in the window:
/// w_min when it isolates everywhere, +inf when a stable stretch still has T_abs >= 1 at w_max.
/// Crossings T_abs = 1 between branch points are located by Newton on `[R; |X|^2/Z^2 - 1]`.
fn isolation_onset(
    hb: &dyn Balance,
    window: (f64, f64),
    v: &View,
    cands: &[Cand],
) -> Result<(Option<Cand>, f64)> {
    let (w0, w1) = window;
    let z = hb.z();
    let t = |i: usize| v.xs[i].hypot(v.xc[i]) / z;
    // the points with T_abs >= 1, then the crossings in branch order
    let mut pts: Vec<Cand> = cands
        .iter()
        .filter(|c| c.x[0].hypot(c.x[1]) / z >= 1.0)
        .copied()
        .collect();
    let n = v.omega.len();
    for i in 0..n.saturating_sub(1) {
        let j = i + 1;
        if !(v.stable[i] && v.stable[j]) {
            continue;
        }
        let (wa, wb) = (v.omega[i], v.omega[j]);
        let (ta, tb) = (t(i), t(j));
        // a stable stretch crossing w_max with T_abs >= 1 there: no isolation in the window
        if (wa - w1) * (wb - w1) < 0.0 {
            let s = (w1 - wa) / (wb - wa);
            if ta + s * (tb - ta) >= 1.0 {
                return Ok((None, f64::INFINITY));
            }
        }
        if (ta >= 1.0) != (tb >= 1.0) {
            let s = (1.0 - ta) / (tb - ta);
            if let Some((x, u)) = hb.solve_iso(v, i, s) {
                if x[2] >= w0 && x[2] <= w1 {
                    let cond = Some(Cond::Iso);
                    pts.push(Cand { x, u, cond });
                }
            }
        }
    }
    Ok(match argmax(&pts, |c| c.x[2]) {
        Some(c) => (Some(c), c.x[2]),
        None => (
            Some(Cand {
                x: [v.xs[0], v.xc[0], w0],
                u: v.u[0],
                cond: Some(Cond::Edge(w0)),
            }),
            w0,
        ),
    })
}

/// Newton on `[R1, R2, |X|^2/Z^2 - 1] = 0` from `x` (None if it does not converge).
fn solve_iso(hb: &Hb1, mut x: [f64; 3]) -> Option<[f64; 3]> {
    let z = hb.z();
    let scale = hb.isolator().kv * z;
    let mut best = (f64::INFINITY, x);
    for _ in 0..30 {
        let e = hb.eval(x[0], x[1], x[2], Side::Auto).ok()?;
        let f = [
            e.r[0] / scale,
            e.r[1] / scale,
            (x[0] * x[0] + x[1] * x[1]) / (z * z) - 1.0,
        ];
        let res = f.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        if res < best.0 {
            best = (res, x);
        }
        let mut a = [[2.0 * x[0] / (z * z), 2.0 * x[1] / (z * z), 0.0]; 3];
        for (ar, jr) in a.iter_mut().zip(&e.jac) {
            *ar = jr.map(|v| v / scale);
        }
        let dx = solve3(a, [-f[0], -f[1], -f[2]])?;
        for k in 0..3 {
            x[k] += dx[k];
        }
        let small = dx[0].abs().max(dx[1].abs()) <= 1e-14 * z.max(x[0].hypot(x[1]))
            && dx[2].abs() <= 1e-14 * x[2].abs();
        if small && f.iter().all(|v| v.abs() < 1e-10) {
            return Some(x);
        }
    }
    converged_at_noise(best)
}

/// The best iterate of a Newton solve whose steps never fell below its step tolerance, when
/// its scaled residual is at rounding level anyway (below 1e-12): a crossing of T_abs = 1
/// where T_abs is flat has an ill-conditioned omega, whose rounding noise (~1e-16 over
/// dT_abs/domega) can stay above a step tolerance of 1e-14 relative.
fn converged_at_noise<X>((res, x): (f64, X)) -> Option<X> {
    (res < 1e-12).then_some(x)
}

/// Cramer's rule for a 3x3 system (None when singular).
fn solve3(a: [[f64; 3]; 3], b: [f64; 3]) -> Option<[f64; 3]> {
    let det = |m: &[[f64; 3]; 3]| {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
            - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    let d = det(&a);
    if !(d.is_finite() && d != 0.0) {
        return None;
    }
    let mut x = [0.0; 3];
    for (k, xk) in x.iter_mut().enumerate() {
        let mut m = a;
        for r in 0..3 {
            m[r][k] = b[r];
        }
        *xk = det(&m) / d;
    }
    Some(x)
}

/// The branch of `hb` on `opt` and its metrics.
pub fn evaluate(
    hb: Hb1,
    opt: &ContinuationOptions,
    gradients: bool,
    check: &mut dyn FnMut() -> Result<()>,
) -> Result<(Metrics, crate::cont::Status)> {
    let br = Continuation::run_with_check(hb, opt, check)?;
    let m = branch_metrics(&hb, opt, &br, gradients)?;
    Ok((m, br.status))
}

/// The metrics of a continued branch, read as `qf.frf` reads it.
pub fn branch_metrics(
    hb: &Hb1,
    opt: &ContinuationOptions,
    br: &Branch,
    gradients: bool,
) -> Result<Metrics> {
    let d = hb.d();
    let row = |q: &crate::hb::BranchPoint| {
        let stable = q.floquet_in.max_re < MARGINAL_TOL * q.omega;
        (q.omega, q.xs, q.xc, q.u, stable, q.u <= d || q.kink)
    };
    let window = (opt.w_min, opt.w_max);
    metrics_of(hb, window, &br.points, row, &br.special, gradients)
}

/// The metrics of the branch points `p` of `bal` on `window`, each point read by `row` as
/// (omega [rad/s], Xs [m], Xc [m], U [m], stable, stuck), with the special points `special`.
fn metrics_of<P>(
    bal: &dyn Balance,
    window: (f64, f64),
    p: &[P],
    row: impl Fn(&P) -> (f64, f64, f64, f64, bool, bool),
    special: &[SpecialPoint],
    gradients: bool,
) -> Result<Metrics> {
    let rows: Vec<_> = p.iter().map(row).collect();
    let v = View {
        omega: &rows.iter().map(|r| r.0).collect::<Vec<_>>(),
        xs: &rows.iter().map(|r| r.1).collect::<Vec<_>>(),
        xc: &rows.iter().map(|r| r.2).collect::<Vec<_>>(),
        u: &rows.iter().map(|r| r.3).collect::<Vec<_>>(),
        stable: &rows.iter().map(|r| r.4).collect::<Vec<_>>(),
        stuck: &rows.iter().map(|r| r.5).collect::<Vec<_>>(),
        special,
    };
    metrics(bal, window, &v, gradients)
}

/// The multi-harmonic branch of `mhb` on `opt` and its metrics (no sensitivities).
pub fn evaluate_mhb(
    mhb: Mhb,
    opt: &ContinuationOptions,
    check: &mut dyn FnMut() -> Result<()>,
) -> Result<(Metrics, crate::cont::Status)> {
    let br = MhbContinuation::run_with_check(mhb.clone(), opt, check)?;
    let m = mhb_branch_metrics(&mhb, opt, &br)?;
    Ok((m, br.status))
}

/// The metrics of a continued multi-harmonic branch, read as `qf.frf(..., harmonics=H)` reads
/// it: the first-harmonic coefficients (Xs, Xc) of x, U = |(Xs - Z, Xc)| (the first harmonic of
/// u), stable from Hill, stuck when the element never slips over the period.
pub fn mhb_branch_metrics(mhb: &Mhb, opt: &ContinuationOptions, br: &MhbBranch) -> Result<Metrics> {
    let Some(i1) = mhb.layout().sin_index(1) else {
        return invalid("harmonics", 0.0, "a layout containing the first harmonic");
    };
    let z = mhb.z();
    let row = |q: &crate::mhb::MhbPoint| {
        let (xs, xc) = (q.q[i1], q.q[i1 + 1]);
        let stable = q.max_re < MARGINAL_TOL * q.omega;
        (q.omega, xs, xc, (xs - z).hypot(xc), stable, q.stuck)
    };
    let q: Vec<f64> = br.points.iter().flat_map(|q| q.q.iter().copied()).collect();
    let special: Vec<SpecialPoint> = br
        .special
        .iter()
        .map(|s| SpecialPoint {
            kind: s.kind,
            xs: s.q[i1],
            xc: s.q[i1 + 1],
            omega: s.omega,
            u: (s.q[i1] - z).hypot(s.q[i1 + 1]),
            index: s.index,
            smooth: s.smooth,
            refined: s.refined,
        })
        .collect();
    let bal = MhbMetrics { mhb, q: &q };
    let window = (opt.w_min, opt.w_max);
    metrics_of(&bal, window, &br.points, row, &special, false)
}

/// One entry of a map: the metrics, or the error of its continuation, and the branch status.
pub type Entry = std::result::Result<(Metrics, crate::cont::Status), QzsError>;

/// Every design `(isolator, Z)` with its options, over rayon on `threads` threads (0: all
/// cores). `aft = Some((H, samples))`: the multi-harmonic balance on the odd orders up to H
/// ([`evaluate_mhb`]; no sensitivities), None: the single-harmonic one. `cancel` stops the
/// remaining entries (each running continuation stops within one point: they poll it); `done`
/// counts finished entries. Entries are independent and each is computed exactly as alone, so
/// the results do not depend on the thread count.
pub fn map(
    designs: &[(Isolator, f64, ContinuationOptions)],
    aft: Option<(usize, usize)>,
    gradients: bool,
    threads: usize,
    cancel: &AtomicBool,
    done: &AtomicUsize,
) -> Result<Vec<Entry>> {
    let pool = crate::thread_pool(threads)?;
    let out: Vec<Entry> = pool.install(|| {
        designs
            .par_iter()
            .map(|(iso, z, opt)| {
                crate::poll::cancelled(cancel)?;
                let mut check = || crate::poll::cancelled(cancel);
                let r = match aft {
                    None => {
                        Hb1::new(iso, *z).and_then(|hb| evaluate(hb, opt, gradients, &mut check))
                    }
                    Some((h, samples)) => Layout::odd(h)
                        .and_then(|lay| Mhb::new(iso, *z, lay, samples))
                        .and_then(|mhb| evaluate_mhb(mhb, opt, &mut check)),
                };
                done.fetch_add(1, Ordering::Relaxed);
                r
            })
            .collect()
    });
    crate::poll::cancelled(cancel)?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The single-harmonic branch of `iso` at Z = `zhat` a on (0.02, 0.6) omega_n.
    pub(crate) fn branch_of(iso: Isolator, zhat: f64) -> (Hb1, ContinuationOptions, Branch) {
        let z = zhat * iso.a;
        let hb = Hb1::new(&iso, z).unwrap();
        let wn = iso.omega_n();
        let opt = ContinuationOptions::for_isolator(&iso, 0.02 * wn, 0.6 * wn);
        let br = Continuation::run(hb, &opt).unwrap();
        (hb, opt, br)
    }

    #[test]
    fn jump_down_is_the_first_fold_and_peak_bounds_stable_points() {
        let (hb, opt, br) = branch_of(crate::testing::paper_with_slip(10.0), 0.055);
        let m = branch_metrics(&hb, &opt, &br, false).unwrap();
        let wn = hb.isolator().omega_n();
        // README: the jump-down fold at Omega = 0.183 (to the 3 digits printed there)
        assert!(
            (m.values[4] / wn - 0.183).abs() < 5e-4,
            "{}",
            m.values[4] / wn
        );
        let z = hb.z();
        for q in &br.points {
            if q.floquet_in.max_re < MARGINAL_TOL * q.omega && q.omega <= opt.w_max {
                assert!(q.xs.hypot(q.xc) / z <= m.values[0]);
                assert!(q.u <= m.values[9]);
            }
        }
        assert_eq!(m.values[11], 1.0);
    }

    /// The multi-harmonic metrics at H = 1 (the AFT branch, its T_abs = 1 Newton) against the
    /// closed form: the AFT sampling error of the slip kink, measured <= 3.1e-5 relative
    /// (omega of a flat U maximum), <= 3e-7 for the rest; bound 1e-4. No energy, no gradients.
    #[test]
    fn mhb_metrics_at_h1_match_the_closed_form() {
        let (hb, opt, br) = branch_of(crate::testing::paper_with_slip(5.0), 0.035);
        let a = branch_metrics(&hb, &opt, &br, false).unwrap();
        let mhb = Mhb::new(
            hb.isolator(),
            hb.z(),
            Layout::odd(1).unwrap(),
            crate::mhb::default_samples(1),
        )
        .unwrap();
        let bm = MhbContinuation::run(mhb.clone(), &opt).unwrap();
        let b = mhb_branch_metrics(&mhb, &opt, &bm).unwrap();
        for (name, (&x, &y)) in METRIC_NAMES.iter().zip(a.values.iter().zip(&b.values)) {
            if *name == "energy_at_peak" {
                assert!(y.is_nan());
            } else if x.is_nan() {
                assert!(y.is_nan(), "{name}");
            } else {
                assert!((y - x).abs() <= 1e-4 * x.abs(), "{name}: {x} {y}");
            }
        }
        let q: Vec<f64> = bm.points.iter().flat_map(|p| p.q.clone()).collect();
        let omega: Vec<f64> = bm.points.iter().map(|p| p.omega).collect();
        let f = vec![false; omega.len()];
        let v = View {
            omega: &omega,
            xs: &omega,
            xc: &omega,
            u: &omega,
            stable: &f,
            stuck: &f,
            special: &[],
        };
        let bal = MhbMetrics { mhb: &mhb, q: &q };
        assert!(metrics(&bal, (opt.w_min, opt.w_max), &v, true).is_err());
    }

    #[test]
    fn solve3_matches_a_known_solution() {
        let a = [[2.0, 1.0, 0.0], [1.0, 3.0, 1.0], [0.0, 1.0, 4.0]];
        let x = [1.0, -2.0, 0.5];
        let b = [
            2.0 * x[0] + x[1],
            x[0] + 3.0 * x[1] + x[2],
            x[1] + 4.0 * x[2],
        ];
        let y = solve3(a, b).unwrap();
        for k in 0..3 {
            assert!((y[k] - x[k]).abs() < 1e-14);
        }
    }
}
