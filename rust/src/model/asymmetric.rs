//! The friction element with a static load through the contact: asymmetric slip thresholds.
//!
//! The contact sticks while `L - muN <= g(s) <= L + muN` (L = `static_load`, muN =
//! `slip_force`), i.e. while the stretch `s = u - w` lies in `[s_dn, s_up]`,
//! `g(s_dn) = L - muN`, `g(s_up) = L + muN`, width `D = s_up - s_dn`.
//!
//! Under prescribed `u = u0 + U sin psi`, starting stuck at `w = 0`:
//!
//! * `2U > D`: the steady loop slips both ways and does not depend on `u0`. With
//!   `theta1 = 2 asin(sqrt(D / (2U)))`: stick on `[pi/2, pi/2 + theta1]` with
//!   `s = s_up - 2U sin^2((psi - pi/2)/2)`, slip down on `[pi/2 + theta1, 3pi/2]` with
//!   `F = L - muN`, stick on `[3pi/2, 3pi/2 + theta1]` with `s = s_dn + 2U sin^2((psi - 3pi/2)/2)`,
//!   slip up on `[3pi/2 + theta1, 5pi/2]` with `F = L + muN`. In the symmetric case
//!   (L = 0, D = 2d) this is the loop of [`crate::model::element`].
//! * `2U <= D`: the contact shakes down to a stuck loop `s = s0 + U sin psi`, with `s0 = u0`
//!   when `[u0 - U, u0 + U]` fits in `[s_dn, s_up]`, else `s0 = s_up - U` (the first rise
//!   slipped up) or `s0 = s_dn + U` (the first fall slipped down).
//!
//! Fourier coefficients `F ~ A0 + sum_k a_k cos(k psi) + b_k sin(k psi)` (mean and all orders,
//! even ones included: the loop has no half-wave symmetry when L != 0): the slip plateaus in
//! closed form, each stick arc by composite Gauss-Legendre in psi on panels no longer than a/4
//! in s (the integrand is analytic on each arc, whose end points are the exact break points, so
//! the rule converges exponentially; the nearest singularities of g are at s = +-i a).
//! The U-derivatives of a_1, b_1 come from the same nodes (the force is continuous at the
//! break points, so the Leibniz end terms cancel).

use std::f64::consts::{FRAC_PI_2, PI};

use crate::error::{invalid, non_negative, Result};
use crate::math::gauss;
use crate::model::element::slip_thresholds;
use crate::model::params::Isolator;

/// Gauss-Legendre points per panel.
const GL_ORDER: usize = 20;
/// Longest panel in spring stretch, as a fraction of a.
const PANEL_S: f64 = 0.25;

/// The element with the (possibly asymmetric) slip thresholds precomputed.
#[derive(Debug, Clone, Copy)]
pub struct AsymElement {
    iso: Isolator,
    s_dn: f64,
    s_up: f64,
}

/// Mean, cosine and sine coefficients of the steady element force.
#[derive(Debug, Clone, PartialEq)]
pub struct Harmonics {
    /// Mean force A0 [N].
    pub mean: f64,
    /// a_k, k = 1..=H [N] (cosine, in the phase of u).
    pub cos: Vec<f64>,
    /// b_k, k = 1..=H [N] (sine).
    pub sin: Vec<f64>,
    /// d b_1 / dU and d a_1 / dU [N/m].
    pub dfs: f64,
    pub dfc: f64,
}

/// One smooth piece of the loop.
enum Arc {
    /// Stick: s(psi) = base + amp * shape(psi), ds/dU = dshape(psi).
    Stick { p0: f64, p1: f64, kind: StickKind },
    /// Slip: constant force.
    Slip { p0: f64, p1: f64, force: f64 },
}

#[derive(Clone, Copy)]
enum StickKind {
    /// s = s_up - 2U sin^2((psi - pi/2)/2)
    FromTop,
    /// s = s_dn + 2U sin^2((psi - 3pi/2)/2)
    FromBottom,
    /// s = s0 + U sin psi; ds/dU = sin psi + ds0/dU
    Stuck { s0: f64, ds0: f64 },
}

impl AsymElement {
    /// Builds the element. Refuses a static load the contact cannot hold at rest
    /// (`static_load >= slip_force`: the payload slides), a bistable spring with friction, and
    /// invalid parameters.
    pub fn new(iso: &Isolator) -> Result<Self> {
        iso.validate()?;
        if iso.has_friction() && iso.static_load >= iso.slip_force {
            return invalid(
                "static_load",
                iso.static_load,
                "0 <= static_load < slip_force [N] (a larger load slides the payload: \
                          the contact cannot hold it at rest)",
            );
        }
        let (s_dn, s_up) = slip_thresholds(iso)?;
        Ok(AsymElement {
            iso: *iso,
            s_dn,
            s_up,
        })
    }

    /// True when the steady loop under amplitude U slips (2U > s_up - s_dn).
    pub fn slips(&self, u: f64) -> bool {
        2.0 * u > self.s_up - self.s_dn
    }

    fn theta1(&self, u: f64) -> f64 {
        let half = 0.5 * (self.s_up - self.s_dn) / u;
        // theta1 = 2 asin(sqrt(h)) = pi - 2 asin(sqrt(1 - h)): the better-conditioned one.
        if half <= 0.5 {
            2.0 * half.sqrt().asin()
        } else {
            PI - 2.0 * (1.0 - half).sqrt().asin()
        }
    }

    /// Stuck offset s0 of the shaken-down loop and its U-derivative.
    fn stuck_offset(&self, u0: f64, u: f64) -> (f64, f64) {
        if u0 + u > self.s_up {
            (self.s_up - u, -1.0)
        } else if u0 - u < self.s_dn {
            (self.s_dn + u, 1.0)
        } else {
            (u0, 0.0)
        }
    }

    fn arcs(&self, u0: f64, u: f64) -> Vec<Arc> {
        let (lo, hi) = self.iso.force_thresholds();
        if self.slips(u) {
            let t1 = self.theta1(u);
            // each half period [p0, p1]: a stick arc of theta1 from its threshold, then the slip
            let halves = [
                (FRAC_PI_2, 1.5 * PI, StickKind::FromTop, lo),
                (1.5 * PI, 2.5 * PI, StickKind::FromBottom, hi),
            ];
            halves
                .into_iter()
                .flat_map(|(p0, p1, kind, force)| {
                    let p = p0 + t1;
                    [
                        Arc::Stick { p0, p1: p, kind },
                        Arc::Slip { p0: p, p1, force },
                    ]
                })
                .collect()
        } else {
            let (s0, ds0) = self.stuck_offset(u0, u);
            vec![Arc::Stick {
                p0: 0.0,
                p1: 2.0 * PI,
                kind: StickKind::Stuck { s0, ds0 },
            }]
        }
    }

    fn stretch(&self, kind: StickKind, u: f64, psi: f64) -> (f64, f64) {
        match kind {
            StickKind::FromTop => {
                let sh = (0.5 * (psi - FRAC_PI_2)).sin();
                (self.s_up - 2.0 * u * sh * sh, -2.0 * sh * sh)
            }
            StickKind::FromBottom => {
                let sh = (0.5 * (psi - 1.5 * PI)).sin();
                (self.s_dn + 2.0 * u * sh * sh, 2.0 * sh * sh)
            }
            StickKind::Stuck { s0, ds0 } => {
                let sn = psi.sin();
                (s0 + u * sn, sn + ds0)
            }
        }
    }

    /// Element force on the steady loop at phase psi of u = u0 + U sin psi [N].
    pub fn loop_force(&self, u0: f64, u: f64, psi: f64) -> f64 {
        let arcs = self.arcs(u0, u);
        let p = if self.slips(u) {
            (psi - FRAC_PI_2).rem_euclid(2.0 * PI) + FRAC_PI_2
        } else {
            psi
        };
        for arc in &arcs {
            match *arc {
                Arc::Stick { p0, p1, kind } if p >= p0 && p <= p1 => {
                    return self.iso.spring_force(self.stretch(kind, u, p).0)
                }
                Arc::Slip { p0, p1, force } if p >= p0 && p <= p1 => return force,
                _ => {}
            }
        }
        // the stuck loop at psi outside [0, 2pi]
        let (s0, _) = self.stuck_offset(u0, u);
        self.iso.spring_force(s0 + u * psi.sin())
    }

    /// Mean and harmonics 1..=h of the steady element force, with d b_1/dU and d a_1/dU.
    pub fn harmonics(&self, u0: f64, u: f64, h: usize) -> Result<Harmonics> {
        non_negative("U", u, "0 <= U < inf [m] (relative amplitude)")?;
        if !u0.is_finite() {
            return invalid("u0", u0, "-inf < u0 < inf [m] (mean relative motion)");
        }
        self.harmonics_with(u0, u, h, GL_ORDER, PANEL_S)
    }

    /// The same with a chosen Gauss-Legendre order and panel length (for convergence checks).
    pub fn harmonics_with(
        &self,
        u0: f64,
        u: f64,
        h: usize,
        order: usize,
        panel_s: f64,
    ) -> Result<Harmonics> {
        let iso = &self.iso;
        let mut mean = 0.0;
        let mut ca = vec![0.0; h];
        let mut sb = vec![0.0; h];
        let (mut dfs, mut dfc) = (0.0, 0.0);
        let rule = gauss::rule(order);
        for arc in self.arcs(u0, u) {
            match arc {
                Arc::Slip { p0, p1, force } => {
                    mean += force * (p1 - p0);
                    for k in 1..=h {
                        let kf = k as f64;
                        ca[k - 1] += force * ((kf * p1).sin() - (kf * p0).sin()) / kf;
                        sb[k - 1] += force * ((kf * p0).cos() - (kf * p1).cos()) / kf;
                    }
                }
                Arc::Stick { p0, p1, kind } => {
                    // s-range of the arc bounds the panel count
                    let span = match kind {
                        StickKind::Stuck { .. } => 2.0 * u,
                        _ => self.s_up - self.s_dn,
                    };
                    let mut n = ((span / (panel_s * iso.a)).ceil() as usize).clamp(1, 4096);
                    if let StickKind::Stuck { .. } = kind {
                        // a whole period: at least one panel per quarter, aligned with them
                        n = n.div_ceil(4).max(1) * 4;
                    }
                    let hp = (p1 - p0) / n as f64;
                    for j in 0..n {
                        let c = p0 + (j as f64 + 0.5) * hp;
                        for (xi, wi) in rule.x.iter().zip(&rule.w) {
                            let psi = c + 0.5 * hp * xi;
                            let w = wi * 0.5 * hp;
                            let (s, dsdu) = self.stretch(kind, u, psi);
                            let (g, kk) = iso.force_and_stiffness(s);
                            mean += w * g;
                            let (sn1, cs1) = psi.sin_cos();
                            // cos/sin of k psi by the angle-addition recurrence
                            let (mut sk, mut ck) = (sn1, cs1);
                            for k in 0..h {
                                ca[k] += w * g * ck;
                                sb[k] += w * g * sk;
                                let (s2, c2) = (sk * cs1 + ck * sn1, ck * cs1 - sk * sn1);
                                sk = s2;
                                ck = c2;
                            }
                            dfs += w * kk * dsdu * sn1;
                            dfc += w * kk * dsdu * cs1;
                        }
                    }
                }
            }
        }
        for v in ca.iter_mut().chain(sb.iter_mut()) {
            *v /= PI;
        }
        Ok(Harmonics {
            mean: mean / (2.0 * PI),
            cos: ca,
            sin: sb,
            dfs: dfs / PI,
            dfc: dfc / PI,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::element::{Element, FourierMethod};

    #[test]
    fn symmetric_limit_matches_the_closed_form_element() {
        // L = 0: the asymmetric element must reproduce the symmetric one (odd harmonics only).
        let iso = Isolator::paper();
        let el = Element::new(&iso).unwrap();
        let asym = AsymElement::new(&iso).unwrap();
        for &u in &[0.005, 0.02, 0.05, 0.1, 0.4] {
            let f = el.fourier(u, FourierMethod::Analytic).unwrap();
            let hm = asym.harmonics(0.0, u, 4).unwrap();
            let scale = f.fs.abs().max(f.fc.abs()).max(1.0);
            assert!(
                (hm.sin[0] - f.fs).abs() < 1e-12 * scale,
                "{u} {} {}",
                hm.sin[0],
                f.fs
            );
            assert!((hm.cos[0] - f.fc).abs() < 1e-12 * scale);
            assert!((hm.dfs - f.dfs).abs() < 1e-9 * f.dfs.abs().max(1.0));
            assert!((hm.dfc - f.dfc).abs() < 1e-9 * f.dfc.abs().max(1.0));
            assert!(hm.mean.abs() < 1e-12 * scale);
            assert!(hm.cos[1].abs() < 1e-12 * scale && hm.sin[1].abs() < 1e-12 * scale);
        }
    }

    #[test]
    fn converges_with_order_and_panels() {
        let iso = Isolator {
            static_load: 9.81,
            ..Isolator::paper()
        };
        let e = AsymElement::new(&iso).unwrap();
        for &u in &[0.003, 0.02, 0.3] {
            let a = e.harmonics_with(0.0, u, 6, 20, 0.25).unwrap();
            let b = e.harmonics_with(0.0, u, 6, 40, 0.1).unwrap();
            for k in 0..6 {
                assert!((a.cos[k] - b.cos[k]).abs() < 1e-12 * 20.0);
                assert!((a.sin[k] - b.sin[k]).abs() < 1e-12 * 20.0);
            }
            assert!((a.mean - b.mean).abs() < 1e-12 * 20.0);
        }
    }

    #[test]
    fn refuses_a_load_the_contact_cannot_hold() {
        let iso = Isolator {
            static_load: 10.0,
            ..Isolator::paper()
        };
        let e = AsymElement::new(&iso).unwrap_err();
        assert!(
            e.to_string().starts_with("static_load = 10 is invalid"),
            "{e}"
        );
    }
}
