//! Dormand-Prince 5(4) tableau (Dormand & Prince 1980) with Shampine's 4th-order continuous
//! extension, as named constants in the layout of scipy's `integrate/_ivp/rk.py` (`RK45`).
//!
//! * `C[i]` nodes, `A_i` rows of the strictly lower-triangular matrix (row `i` has `i` entries),
//! * `B` 5th-order weights (the propagated solution; FSAL: `B` equals the last row `A_6`),
//! * `E` weights of the error estimate `y5 - y4` over the seven stages (the 7th stage is the
//!   FSAL evaluation `f(t + h, y1)`),
//! * `P[j]` dense-output coefficients: `y(t0 + theta h) = y0 + h sum_j K_j sum_i P[j][i] theta^(i+1)`.

/// Safety factor of the step-size controller.
pub const SAFETY: f64 = 0.9;
/// Smallest step-size reduction after a rejected or accepted step.
pub const MIN_FACTOR: f64 = 0.2;
/// Largest step-size increase after an accepted step.
pub const MAX_FACTOR: f64 = 10.0;
/// Order of the error estimator plus one (for the exponents of the controller).
pub const ERROR_ORDER: f64 = 5.0;

pub const C: [f64; 6] = [0.0, 1.0 / 5.0, 3.0 / 10.0, 4.0 / 5.0, 8.0 / 9.0, 1.0];

pub const A_1: [f64; 1] = [1.0 / 5.0];
pub const A_2: [f64; 2] = [3.0 / 40.0, 9.0 / 40.0];
pub const A_3: [f64; 3] = [44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0];
pub const A_4: [f64; 4] = [
    19372.0 / 6561.0,
    -25360.0 / 2187.0,
    64448.0 / 6561.0,
    -212.0 / 729.0,
];
pub const A_5: [f64; 5] = [
    9017.0 / 3168.0,
    -355.0 / 33.0,
    46732.0 / 5247.0,
    49.0 / 176.0,
    -5103.0 / 18656.0,
];

pub const B: [f64; 6] = [
    35.0 / 384.0,
    0.0,
    500.0 / 1113.0,
    125.0 / 192.0,
    -2187.0 / 6784.0,
    11.0 / 84.0,
];

pub const E: [f64; 7] = [
    -71.0 / 57600.0,
    0.0,
    71.0 / 16695.0,
    -71.0 / 1920.0,
    17253.0 / 339200.0,
    -22.0 / 525.0,
    1.0 / 40.0,
];

pub const P: [[f64; 4]; 7] = [
    [
        1.0,
        -8048581381.0 / 2820520608.0,
        8663915743.0 / 2820520608.0,
        -12715105075.0 / 11282082432.0,
    ],
    [0.0, 0.0, 0.0, 0.0],
    [
        0.0,
        131558114200.0 / 32700410799.0,
        -68118460800.0 / 10900136933.0,
        87487479700.0 / 32700410799.0,
    ],
    [
        0.0,
        -1754552775.0 / 470086768.0,
        14199869525.0 / 1410260304.0,
        -10690763975.0 / 1880347072.0,
    ],
    [
        0.0,
        127303824393.0 / 49829197408.0,
        -318862633887.0 / 49829197408.0,
        701980252875.0 / 199316789632.0,
    ],
    [
        0.0,
        -282668133.0 / 205662961.0,
        2019193451.0 / 616988883.0,
        -1453857185.0 / 822651844.0,
    ],
    [
        0.0,
        40617522.0 / 29380423.0,
        -110615467.0 / 29380423.0,
        69997945.0 / 29380423.0,
    ],
];

#[cfg(test)]
mod tests {
    use super::*;

    fn rows() -> [&'static [f64]; 5] {
        [&A_1, &A_2, &A_3, &A_4, &A_5]
    }

    #[test]
    fn consistency_conditions() {
        // Exact rationals rounded once each: sums agree to a few ulps.
        let sb: f64 = B.iter().sum();
        assert!((sb - 1.0).abs() < 4e-16, "sum(B) = {sb}");
        for (i, row) in rows().iter().enumerate() {
            let s: f64 = row.iter().sum();
            assert!((s - C[i + 1]).abs() < 8e-15, "row {} sums to {s}", i + 1);
        }
        // FSAL: the last stage of the next step is f(t+h, y1), i.e. B is the 7th row of A.
        // E sums to zero (difference of two weight vectors that each sum to one).
        let se: f64 = E.iter().sum();
        assert!(se.abs() < 1e-16, "sum(E) = {se}");
        // Continuous extension: at theta = 1 it reproduces B (P row sums = B, 0 for stage 7).
        for j in 0..7 {
            let s: f64 = P[j].iter().sum();
            let b = if j < 6 { B[j] } else { 0.0 };
            assert!((s - b).abs() < 2e-14, "P row {j}: {s} vs {b}");
        }
        // Order conditions of the 5th-order weights up to order 3: sum b c = 1/2, b c^2 = 1/3.
        let bc: f64 = (0..6).map(|i| B[i] * C[i]).sum();
        let bc2: f64 = (0..6).map(|i| B[i] * C[i] * C[i]).sum();
        let bc4: f64 = (0..6).map(|i| B[i] * C[i].powi(4)).sum();
        assert!((bc - 0.5).abs() < 1e-15 && (bc2 - 1.0 / 3.0).abs() < 1e-15);
        assert!((bc4 - 0.2).abs() < 1e-15);
    }
}
