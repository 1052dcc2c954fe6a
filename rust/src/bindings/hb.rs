//! Bindings of the single-harmonic balance: residual, corrector, Hill's method and the whole
//! continuation (returned as a dict of numpy arrays).

use numpy::{IntoPyArray, PyArray1};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use super::{poll_signals, PyIsolator};
use crate::hb::continuation::{Constraint, Continuation};
use crate::hb::{floquet, ContinuationOptions, Hb1, Side};
use num_complex::Complex64;

fn side(name: &str) -> PyResult<Side> {
    match name {
        "auto" => Ok(Side::Auto),
        "stuck" => Ok(Side::Stuck),
        "slip" => Ok(Side::Slip),
        other => Err(PyValueError::new_err(format!(
            "side = {other:?} is invalid: allowed values are \"auto\", \"stuck\", \"slip\""
        ))),
    }
}

type Jac = [[f64; 3]; 2];
/// A special point as (kind, Xs, Xc, omega, U, index, smooth, refined).
type Special = (&'static str, f64, f64, f64, f64, usize, bool, bool);
/// A complex number as (re, im).
type C = (f64, f64);

/// (R, dR/d(Xs, Xc, omega), U) at one point.
#[pyfunction]
#[pyo3(signature = (iso, z, xs, xc, omega, side_name = "auto"))]
fn hb_residual(
    iso: PyIsolator,
    z: f64,
    xs: f64,
    xc: f64,
    omega: f64,
    side_name: &str,
) -> PyResult<([f64; 2], Jac, f64)> {
    let iso = iso.core()?;
    let hb = Hb1::new(&iso, z)?;
    let e = hb.eval(xs, xc, omega, side(side_name)?)?;
    Ok((e.r, e.jac, e.u))
}

/// Pseudo-arc-length corrector in scaled unknowns y = (Xs/Z, Xc/Z, omega/omega_scale):
/// returns (y, iterations, converged, physical Jacobian at y, scaled residual norm).
#[pyfunction]
#[pyo3(signature = (iso, z, y_pred, tangent, omega_scale, max_iter = 12))]
fn hb_correct(
    iso: PyIsolator,
    z: f64,
    y_pred: [f64; 3],
    tangent: [f64; 3],
    omega_scale: f64,
    max_iter: usize,
) -> PyResult<([f64; 3], usize, bool, Jac, f64)> {
    let iso = iso.core()?;
    let hb = Hb1::new(&iso, z)?;
    let cont = Continuation::new(hb, omega_scale)?;
    let n = tangent.iter().map(|v| v * v).sum::<f64>().sqrt();
    if !(n.is_finite() && n > 0.0) || y_pred.iter().any(|v| !v.is_finite()) {
        return Err(PyValueError::new_err(
            "tangent must be a finite non-zero 3-vector and y_pred finite",
        ));
    }
    let t = [tangent[0] / n, tangent[1] / n, tangent[2] / n];
    let c = cont.correct(y_pred, Constraint::Arc { t, y_pred }, Side::Auto, max_iter);
    let jac = c.eval.map(|e| e.phys.jac).unwrap_or([[f64::NAN; 3]; 2]);
    Ok((c.y, c.iterations, c.converged, jac, c.residual))
}

/// Floquet exponents (two, largest real part first) and all four quartic roots, as (re, im).
#[pyfunction]
fn floquet_exponents(m: f64, c: f64, omega: f64, a: [[f64; 2]; 2]) -> PyResult<([C; 2], [C; 4])> {
    if !(m.is_finite() && m > 0.0 && c.is_finite() && c >= 0.0 && omega.is_finite() && omega > 0.0)
    {
        return Err(PyValueError::new_err(format!(
            "need 0 < m < inf, 0 <= c < inf, 0 < omega < inf; got m = {m}, c = {c}, omega = {omega}"
        )));
    }
    let f = floquet(m, c, omega, a);
    let c = |z: &Complex64| (z.re, z.im);
    Ok((f.exponents.map(|z| c(&z)), f.roots.map(|z| c(&z))))
}

fn arr<'py, T: numpy::Element>(py: Python<'py>, v: Vec<T>) -> Bound<'py, PyArray1<T>> {
    v.into_pyarray(py)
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
        }
    }
}

/// The whole continuation on the window (w_min, w_max) [rad/s]; a dict of per-point numpy
/// arrays, special points and status.
#[pyfunction]
fn hb_continue<'py>(
    py: Python<'py>,
    iso: PyIsolator,
    z: f64,
    window: (f64, f64),
    options: PyOptions,
) -> PyResult<Bound<'py, PyDict>> {
    let iso = iso.core()?;
    let hb = Hb1::new(&iso, z)?;
    let opt = options.core(&iso, window, true);
    let br = py.detach(|| Continuation::run_with_check(hb, &opt, &mut poll_signals))?;
    let p = &br.points;
    let col = |f: &dyn Fn(&crate::hb::BranchPoint) -> f64| p.iter().map(f).collect::<Vec<f64>>();
    let out = PyDict::new(py);
    out.set_item("xs", arr(py, col(&|q| q.xs)))?;
    out.set_item("xc", arr(py, col(&|q| q.xc)))?;
    out.set_item("omega", arr(py, col(&|q| q.omega)))?;
    out.set_item("u", arr(py, col(&|q| q.u)))?;
    out.set_item("domega_ds", arr(py, col(&|q| q.t_out[2])))?;
    out.set_item("max_re", arr(py, col(&|q| q.floquet_in.max_re)))?;
    out.set_item(
        "floquet1_re",
        arr(py, col(&|q| q.floquet_in.exponents[0].re)),
    )?;
    out.set_item(
        "floquet1_im",
        arr(py, col(&|q| q.floquet_in.exponents[0].im)),
    )?;
    out.set_item(
        "floquet2_re",
        arr(py, col(&|q| q.floquet_in.exponents[1].re)),
    )?;
    out.set_item(
        "floquet2_im",
        arr(py, col(&|q| q.floquet_in.exponents[1].im)),
    )?;
    out.set_item(
        "kink",
        arr(py, p.iter().map(|q| q.kink).collect::<Vec<bool>>()),
    )?;
    out.set_item(
        "iterations",
        arr(
            py,
            p.iter().map(|q| q.iterations as i64).collect::<Vec<i64>>(),
        ),
    )?;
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
    out.set_item("special", special)?;
    set_summary(py, &out, &br, None)?;
    Ok(out)
}

/// Status, message, omega_scale and the work counters of a branch into `out`; `samples`: the
/// AFT samples of a multi-harmonic branch (then its residual evaluations are counted too).
pub(crate) fn set_summary<P, S>(
    py: Python<'_>,
    out: &Bound<'_, PyDict>,
    br: &crate::cont::Branch<P, S>,
    samples: Option<usize>,
) -> PyResult<()> {
    out.set_item("status", br.status.name())?;
    out.set_item("message", br.message.clone())?;
    out.set_item("omega_scale", br.omega_scale)?;
    let st = PyDict::new(py);
    st.set_item("steps_accepted", br.stats.steps_accepted)?;
    st.set_item("steps_rejected", br.stats.steps_rejected)?;
    st.set_item("newton_iterations", br.stats.newton_iterations)?;
    if let Some(n) = samples {
        out.set_item("samples", n)?;
        st.set_item("evaluations", br.stats.evaluations)?;
    }
    st.set_item("refine_evaluations", br.stats.refine_evaluations)?;
    out.set_item("stats", st)?;
    Ok(())
}

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(hb_residual, m)?)?;
    m.add_function(wrap_pyfunction!(hb_correct, m)?)?;
    m.add_function(wrap_pyfunction!(floquet_exponents, m)?)?;
    m.add_function(wrap_pyfunction!(hb_continue, m)?)?;
    Ok(())
}
