//! Checks and isolators shared by the unit tests.

use crate::model::params::Isolator;

/// Table 1 with the slip force `slip_force` [N].
pub(crate) fn paper_with_slip(slip_force: f64) -> Isolator {
    Isolator {
        slip_force,
        ..Isolator::paper()
    }
}

/// A stiff spring far from QZS with a moderate slip force: kv = 3e4 N/m, kh = 5e3 N/m,
/// L0 = 0.11 m, slip force 7 N (the rest as Table 1).
pub(crate) fn stiff() -> Isolator {
    Isolator {
        kv: 3e4,
        l0: 0.11,
        kh: 5e3,
        slip_force: 7.0,
        ..Isolator::paper()
    }
}

/// Asserts `|fd - jac(i, j)| < rel * max(floor, |jac(i, j)|)` for every row `i` of `r` and
/// every column `j` of `x`, `fd` the central difference of `r` at `x` with the step `h(j)`;
/// `what` names the point in the message.
pub(crate) fn assert_jacobian(
    x: &[f64],
    h: impl Fn(usize) -> f64,
    r: impl Fn(&[f64]) -> Vec<f64>,
    jac: impl Fn(usize, usize) -> f64,
    (floor, rel): (f64, f64),
    what: &str,
) {
    for j in 0..x.len() {
        let (mut xp, mut xm) = (x.to_vec(), x.to_vec());
        xp[j] += h(j);
        xm[j] -= h(j);
        let (rp, rm) = (r(&xp), r(&xm));
        for i in 0..rp.len() {
            let fd = (rp[i] - rm[i]) / (2.0 * h(j));
            let jij = jac(i, j);
            assert!(
                (fd - jij).abs() < rel * floor.max(jij.abs()),
                "{what}: J[{i},{j}] = {jij} vs fd {fd}"
            );
        }
    }
}

/// Uniform pseudo-random numbers in [-1, 1) (xorshift64 from a fixed seed).
pub(crate) fn uniform() -> impl FnMut() -> f64 {
    let mut s: u64 = 0x2545_F491_4F6C_DD1D;
    move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    }
}

/// `|secant - t|` (max norm) at a corner `y` of a dense branch: the point corrected from the
/// predictor `y + sign h t` on the arc through it, its unit secant from `y` (times `sign`)
/// against the one-sided unit tangent `t` (`sign` -1: the arriving side, +1: the leaving one).
pub(crate) fn corner_secant_error<P>(
    prob: &P,
    y: &nalgebra::DVector<f64>,
    t: &nalgebra::DVector<f64>,
    sign: f64,
    h: f64,
) -> f64
where
    P: crate::cont::BranchProblem<V = nalgebra::DVector<f64>, Side = ()>,
{
    use crate::cont::{correct, Constraint};
    let pred = y + t * (sign * h);
    let cc = correct(
        prob,
        pred.clone(),
        Constraint::Arc { t, y_pred: &pred },
        (),
        20,
        &mut crate::poll::Poll::never(),
    )
    .expect("corrector");
    assert!(cc.converged);
    let secant = (&cc.y - y) * sign;
    (&secant / secant.norm() - t).amax()
}
