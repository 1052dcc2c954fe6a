//! Bindings of the single-harmonic balance: residual, corrector, Hill's method and the whole
//! continuation (returned as an `HbBranch` of numpy arrays).

use numpy::PyArray1;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use super::{pair, poll_signals, result_class, C};
use crate::cont::RunBranch;
use crate::hb::continuation::Continuation;
use crate::hb::{floquet, ContinuationOptions, Hb1, Side};
use crate::Isolator;
use num_complex::Complex64;

/// The side of the slip kink named by the caller (the one check of `side`).
fn side(obj: &Bound<'_, PyAny>) -> PyResult<Side> {
    super::choice(
        obj,
        "side",
        &[
            ("auto", Side::Auto),
            ("stuck", Side::Stuck),
            ("slip", Side::Slip),
        ],
        "\"auto\", \"stuck\", \"slip\"",
    )
}

type Jac = [[f64; 3]; 2];
/// A special point as (kind, Xs, Xc, omega, U, index, smooth, refined).
type Special = (&'static str, f64, f64, f64, f64, usize, bool, bool);

/// (R, dR/d(Xs, Xc, omega), U) at one point.
#[pyfunction]
pub(super) fn hb_residual(
    iso: Isolator,
    z: f64,
    xs: f64,
    xc: f64,
    omega: f64,
    side: &Bound<'_, PyAny>,
) -> PyResult<([f64; 2], Jac, f64)> {
    let hb = Hb1::new(&iso, z)?;
    let e = hb.eval(xs, xc, omega, self::side(side)?)?;
    Ok((e.r, e.jac, e.u))
}

/// Pseudo-arc-length corrector in scaled unknowns y = (Xs/Z, Xc/Z, omega/omega_scale):
/// returns (y, iterations, converged, physical Jacobian at y, scaled residual norm).
#[pyfunction]
#[pyo3(signature = (iso, z, y_pred, tangent, omega_scale, max_iter = 12))]
pub(super) fn hb_correct(
    iso: Isolator,
    z: f64,
    y_pred: [f64; 3],
    tangent: [f64; 3],
    omega_scale: f64,
    max_iter: usize,
) -> PyResult<([f64; 3], usize, bool, Jac, f64)> {
    let hb = Hb1::new(&iso, z)?;
    let cont = Continuation::new(hb, omega_scale)?;
    let n = tangent.iter().map(|v| v * v).sum::<f64>().sqrt();
    if !(n.is_finite() && n > 0.0) || y_pred.iter().any(|v| !v.is_finite()) {
        return Err(PyValueError::new_err(
            "tangent must be a finite non-zero 3-vector and y_pred finite",
        ));
    }
    let t = [tangent[0] / n, tangent[1] / n, tangent[2] / n];
    let c = cont.correct(y_pred, t, Side::Auto, max_iter);
    let jac = c.eval.map(|e| e.phys.jac).unwrap_or([[f64::NAN; 3]; 2]);
    Ok((c.y, c.iterations, c.converged, jac, c.residual))
}

/// Floquet exponents (two, largest real part first) and all four quartic roots, as (re, im).
#[pyfunction]
pub(super) fn floquet_exponents(
    m: f64,
    c: f64,
    omega: f64,
    a: [[f64; 2]; 2],
) -> PyResult<([C; 2], [C; 4])> {
    if !(m.is_finite() && m > 0.0 && c.is_finite() && c >= 0.0 && omega.is_finite() && omega > 0.0)
    {
        return Err(PyValueError::new_err(format!(
            "need 0 < m < inf, 0 <= c < inf, 0 < omega < inf; got m = {m}, c = {c}, omega = {omega}"
        )));
    }
    let f = floquet(m, c, omega, a);
    Ok((f.exponents.map(|z| pair(&z)), f.roots.map(|z| pair(&z))))
}

/// The continuation options as Python passes them: any object with these attributes
/// (`omega_far = None`: [`crate::cont::default_omega_far`]).
#[derive(FromPyObject)]
pub(crate) struct PyOptions {
    ds_initial: f64,
    ds_min: f64,
    ds_max: f64,
    max_angle: f64,
    max_points: usize,
    max_iter: usize,
    target_iter: usize,
    omega_far: Option<f64>,
    refine: bool,
    step_tol: Option<f64>,
    tol_res: Option<f64>,
    tol_step: f64,
    aft_check: bool,
}

impl PyOptions {
    /// The core options for `iso` on the window `(w_min, w_max)` [rad/s].
    pub(crate) fn core(
        &self,
        iso: &crate::Isolator,
        window: (f64, f64),
        hill: bool,
    ) -> ContinuationOptions {
        ContinuationOptions {
            w_min: window.0,
            w_max: window.1,
            ds_initial: self.ds_initial,
            ds_min: self.ds_min,
            ds_max: self.ds_max,
            max_angle: self.max_angle,
            max_points: self.max_points,
            max_iter: self.max_iter,
            target_iter: self.target_iter,
            omega_far: self
                .omega_far
                .unwrap_or_else(|| crate::cont::default_omega_far(iso, window.1)),
            hill,
            refine: self.refine,
            step_tol: self.step_tol,
            tol_res: self.tol_res,
            tol_step: self.tol_step,
            aft_check: self.aft_check,
        }
    }
}

result_class! {
    /// The columns and run data of every branch, the base class of [`HbBranch`] and
    /// `MhbBranch`: one numpy array per column, built once (no copy per access). `omega`
    /// [rad/s], `domega_ds`, `max_re` and the two Floquet exponents [1/s], the Newton
    /// `iterations` per point; the run's `status`, `message`, `omega_scale` [rad/s] and work
    /// counters `stats`.
    #[pyclass(module = "qzsfric._core", frozen, get_all, subclass)]
    BranchColumns(status: &'static str, message: String, omega_scale: f64, stats: Py<PyDict>)
        from [PointColumns] as x {
        omega: f64 = x.0,
        domega_ds: f64 = x.1,
        max_re: f64 = x.2,
        floquet1_re: f64 = x.3[0].re,
        floquet1_im: f64 = x.3[0].im,
        floquet2_re: f64 = x.3[1].re,
        floquet2_im: f64 = x.3[1].im,
        iterations: i64 = x.4 as i64,
    }
}

pub(crate) type Col = Py<PyArray1<f64>>;

/// What [`branch_columns`] reads of a point: omega [rad/s], d omega / ds, max Re of the
/// Floquet exponents and the two exponents [1/s], Newton iterations.
pub(crate) type PointColumns = (f64, f64, f64, [Complex64; 2], usize);

/// The [`BranchColumns`] of `br`, each point read by `pt`; `samples`: see [`stats`].
pub(crate) fn branch_columns<P, S>(
    py: Python<'_>,
    br: &crate::cont::Branch<P, S>,
    pt: impl Fn(&P) -> PointColumns,
    samples: Option<usize>,
) -> PyResult<BranchColumns> {
    let c: Vec<PointColumns> = br.points.iter().map(pt).collect();
    let st = stats(py, br, samples)?.unbind();
    let (status, message, scale) = (br.status.name(), br.message.clone(), br.omega_scale);
    Ok(BranchColumns::new(py, &c, status, message, scale, st))
}

result_class! {
    /// A single-harmonic branch as Python reads it, with the [`BranchColumns`]: `xs`, `xc`, `u`
    /// [m], `kink`; `special` as (kind, Xs [m], Xc [m], omega [rad/s], U [m], index, smooth,
    /// refined).
    #[pyclass(module = "qzsfric._core", frozen, get_all, extends = BranchColumns)]
    HbBranch(special: Vec<Special>) from [crate::hb::BranchPoint] as q {
        xs: f64,
        xc: f64,
        u: f64,
        kink: bool,
    }
}

/// A binding that runs a whole continuation, `#[pyfunction] fn name(py, iso, z, window,
/// options, extra...) -> PyResult<Py<Branch>>`: the arguments every continuation takes (the
/// isolator, the base amplitude Z [m], the window (w_min, w_max) [rad/s] and the
/// [`PyOptions`]), then its own `extra` ones; the caller names them all.
macro_rules! continuation_binding {
    (
        $(#[$m:meta])*
        fn $name:ident(
            $py:ident, $iso:ident, $z:ident, $window:ident, $options:ident $(, $x:ident: $xt:ty)*
        ) -> $branch:ty $body:block
    ) => {
        $(#[$m])*
        #[pyo3::pyfunction]
        pub(super) fn $name(
            $py: pyo3::Python<'_>,
            $iso: $crate::Isolator,
            $z: f64,
            $window: (f64, f64),
            $options: $crate::bindings::hb::PyOptions,
            $($x: $xt,)*
        ) -> pyo3::PyResult<pyo3::Py<$branch>> $body
    };
}
pub(crate) use continuation_binding;

continuation_binding! {
    /// The whole continuation on the window (w_min, w_max) [rad/s] as an [`HbBranch`].
    fn hb_continue(py, iso, z, window, options) -> HbBranch {
        let hb = Hb1::new(&iso, z)?;
        let opt = options.core(&iso, window, true);
        let br = py.detach(|| Continuation::run_with_check(hb, &opt, &mut poll_signals))?;
        let special: Vec<Special> = br
            .special
            .iter()
            .map(|s| {
                (
                    s.kind.name(),
                    s.xs,
                    s.xc,
                    s.omega,
                    s.u,
                    s.index,
                    s.smooth,
                    s.refined,
                )
            })
            .collect();
        let f = |q: &crate::hb::BranchPoint| {
            let fl = &q.floquet_in;
            (q.omega, q.t_out[2], fl.max_re, fl.exponents, q.iterations)
        };
        let base = branch_columns(py, &br, f, None)?;
        let sub = HbBranch::new(py, &br.points, special);
        Py::new(py, PyClassInitializer::from(base).add_subclass(sub))
    }
}

/// The work counters of a branch as a dict; `samples`: the AFT samples of a multi-harmonic
/// branch (then its residual evaluations are counted too).
pub(crate) fn stats<'py, P, S>(
    py: Python<'py>,
    br: &crate::cont::Branch<P, S>,
    samples: Option<usize>,
) -> PyResult<Bound<'py, PyDict>> {
    let st = PyDict::new(py);
    st.set_item("steps_accepted", br.stats.steps_accepted)?;
    st.set_item("steps_rejected", br.stats.steps_rejected)?;
    st.set_item("newton_iterations", br.stats.newton_iterations)?;
    if samples.is_some() {
        st.set_item("evaluations", br.stats.evaluations)?;
    }
    st.set_item("refine_evaluations", br.stats.refine_evaluations)?;
    Ok(st)
}
