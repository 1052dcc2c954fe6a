//! Bindings of the design studies: a map of designs over rayon (GIL released, cancellable,
//! progress counted) and the metrics of one branch as `qf.frf` returns it (`FRF.metrics`).

use numpy::ndarray::{aview1, aview2, s, Array2, Array3};
use numpy::{IntoPyArray, PyArray1, PyArray3, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use super::hb::PyOptions;
use super::mhb::array2;
use super::{slice, Arr1, Arr2, PyIsolator};
use crate::design::{self, Metrics, View, N_METRICS, N_PARAMS};
use crate::error::QzsError;
use crate::hb::{Hb1, SpecialPoint};
use crate::mhb::aft::{Layout, Mhb};
use crate::model::params::Isolator;

type Grads<'py> = Option<Bound<'py, PyArray3<f64>>>;
/// (metrics (n, 12), status codes (n,), gradients (n, 12, 8) or None, [(entry, error)]).
type MapOut<'py> = (
    Arr2<'py>,
    Bound<'py, PyArray1<i64>>,
    Grads<'py>,
    Vec<(usize, String)>,
);

/// Columns of a design row: the nine isolator parameters and Z.
const ROW: usize = 10;

/// The multi-harmonic set-up of a map from its options object: `harmonics` (highest odd
/// order, absent or 1: the single-harmonic balance) with the default samples per period.
fn aft_of(options: &Bound<'_, PyAny>) -> PyResult<Option<(usize, usize)>> {
    let h: usize = match options.getattr_opt("harmonics")? {
        Some(v) if !v.is_none() => v.extract()?,
        _ => 1,
    };
    if !(1..=200).contains(&h) {
        return Err(PyValueError::new_err(format!(
            "harmonics = {h} is invalid: allowed values are integers 1 <= harmonics <= 200"
        )));
    }
    Ok((h > 1).then(|| (h, crate::mhb::default_samples(h))))
}

/// Metrics of every design: `designs` (n, 10) rows (m, kv, kh, a, L0, slip_force, zeta,
/// static_load, payload_mismatch, Z),
/// each continued on `window` with `options` exactly as `hb_continue` does (with
/// `options.harmonics = H > 1`: as `mhb_continue` on the odd orders up to H with the default
/// samples and Hill, the per-point sampling check off: it does not enter the metrics).
#[pyfunction]
#[pyo3(signature = (designs, window, options, gradients, threads, token = None))]
pub(super) fn design_map<'py>(
    py: Python<'py>,
    designs: PyReadonlyArray2<'py, f64>,
    window: (f64, f64),
    options: Bound<'py, PyAny>,
    gradients: bool,
    threads: usize,
    token: Option<PyRef<'py, super::CancelToken>>,
) -> PyResult<MapOut<'py>> {
    let aft = aft_of(&options)?;
    if aft.is_some() && gradients {
        return Err(PyValueError::new_err(
            "gradients = True is invalid with harmonics > 1: sensitivities exist for the \
             single-harmonic balance only (allowed: gradients = False)",
        ));
    }
    let options: PyOptions = options.extract()?;
    let a = designs.as_array();
    if a.ncols() != ROW {
        return Err(PyValueError::new_err(format!(
            "designs must have {ROW} columns (m, kv, kh, a, L0, slip_force, zeta, static_load, \
             payload_mismatch, Z)"
        )));
    }
    let n = a.nrows();
    // invalid rows become error entries, like failed continuations
    let mut rows = Vec::with_capacity(n);
    let mut bad: Vec<(usize, String)> = Vec::new();
    let mut index = Vec::with_capacity(n);
    for i in 0..n {
        let r = a.row(i);
        match Isolator::new(r[0], r[1], r[2], r[3], r[4], r[5], r[6], r[7], r[8]) {
            Ok(iso) => {
                let mut opt = options.core(&iso, window, true);
                if aft.is_some() {
                    opt.aft_check = false;
                }
                rows.push((iso, r[9], opt));
                index.push(i);
            }
            Err(e) => bad.push((i, e.to_string())),
        }
    }
    let (flag, done) = super::CancelToken::shared(token);
    let out = py
        .detach(|| design::map(&rows, aft, gradients, threads, &flag, &done))
        .map_err(PyErr::from)?;
    let mut vals = Array2::<f64>::from_elem((n, N_METRICS), f64::NAN);
    let mut status = vec![-1_i64; n];
    let mut grads = gradients.then(|| Array3::<f64>::from_elem((n, N_METRICS, N_PARAMS), f64::NAN));
    for (k, r) in out.into_iter().enumerate() {
        let i = index[k];
        match r {
            Ok((m, st)) => {
                status[i] = st as i64;
                vals.row_mut(i).assign(&aview1(&m.values));
                if let (Some(g), Some(mg)) = (grads.as_mut(), m.gradients) {
                    g.slice_mut(s![i, .., ..]).assign(&aview2(&mg));
                }
            }
            Err(QzsError::Interrupted) => return Err(QzsError::Interrupted.into()),
            Err(e) => bad.push((i, e.to_string())),
        }
    }
    bad.sort();
    Ok((
        vals.into_pyarray(py),
        status.into_pyarray(py),
        grads.map(|g| g.into_pyarray(py)),
        bad,
    ))
}

/// (metrics (12,), gradients (12, 8) or None) of one branch.
type BranchOut<'py> = (Arr1<'py>, Option<Arr2<'py>>);

/// A special point as `FRF.special` holds it: (kind, Xs, Xc, omega, U, index, smooth, refined).
type PySpecial = (String, f64, f64, f64, f64, usize, bool, bool);

/// One single-harmonic branch as `qf.frf` returns it, read from the attributes of an object
/// (`FRF.metrics` passes a namespace): the isolator, Z [m], the omega window [rad/s], the
/// per-point arrays and the special points.
#[derive(FromPyObject)]
pub(super) struct PyBranch<'py> {
    iso: PyIsolator,
    #[pyo3(attribute("Z"))]
    z: f64,
    window: (f64, f64),
    omega: PyReadonlyArray1<'py, f64>,
    #[pyo3(attribute("Xs"))]
    xs: PyReadonlyArray1<'py, f64>,
    #[pyo3(attribute("Xc"))]
    xc: PyReadonlyArray1<'py, f64>,
    #[pyo3(attribute("U"))]
    u: PyReadonlyArray1<'py, f64>,
    stable: PyReadonlyArray1<'py, bool>,
    stuck: PyReadonlyArray1<'py, bool>,
    special: Vec<PySpecial>,
    /// Multi-harmonic branch: H (0 or 1 with `coefficients` None: single-harmonic), the
    /// samples per period and the coefficients (n_points, len) of x [m] on the odd layout.
    harmonics: usize,
    samples: usize,
    coefficients: Option<PyReadonlyArray2<'py, f64>>,
}

/// The metrics of one branch given as `qf.frf` returns it (per-point arrays and special points);
/// the same code as each entry of `design_map`.
#[pyfunction]
#[pyo3(signature = (branch, gradients))]
pub(super) fn branch_metrics<'py>(
    py: Python<'py>,
    branch: PyBranch<'py>,
    gradients: bool,
) -> PyResult<BranchOut<'py>> {
    let (b, z) = (&branch, branch.z);
    let iso = b.iso.core()?;
    let (omega, xs, xc, u) = (
        slice(&b.omega, "omega")?,
        slice(&b.xs, "xs")?,
        slice(&b.xc, "xc")?,
        slice(&b.u, "u")?,
    );
    let (stable, stuck) = (slice(&b.stable, "stable")?, slice(&b.stuck, "stuck")?);
    let n = omega.len();
    if [xs.len(), xc.len(), u.len(), stable.len(), stuck.len()]
        .iter()
        .any(|&l| l != n)
    {
        return Err(PyValueError::new_err(
            "omega, xs, xc, u, stable, stuck must have equal lengths",
        ));
    }
    // multi-harmonic: U is recomputed here as the map computes it, |(Xs - Z, Xc)|
    let multi = b.coefficients.is_some();
    let u_mh: Vec<f64> = xs.iter().zip(xc).map(|(a, b)| (a - z).hypot(*b)).collect();
    let u = if multi { &u_mh[..] } else { u };
    let mut sp = Vec::with_capacity(b.special.len());
    for &(ref kind, sxs, sxc, som, su, index, smooth, refined) in &b.special {
        let su = if multi { (sxs - z).hypot(sxc) } else { su };
        let kind = design::special_kind(kind).ok_or_else(|| {
            PyValueError::new_err(format!("special point kind {kind:?} is unknown"))
        })?;
        if index >= n {
            return Err(PyValueError::new_err(format!(
                "special point index {index} is out of range (branch of {n} points)"
            )));
        }
        sp.push(SpecialPoint {
            kind,
            xs: sxs,
            xc: sxc,
            omega: som,
            u: su,
            index,
            smooth,
            refined,
        });
    }
    let v = View {
        omega,
        xs,
        xc,
        u,
        stable,
        stuck,
        special: &sp,
    };
    let (window, c) = (b.window, b.coefficients.as_ref());
    let m: Metrics = match c {
        None => {
            let hb = Hb1::new(&iso, z)?;
            py.detach(|| design::metrics(&hb, window, &v, gradients))?
        }
        Some(c) => {
            let mhb = Mhb::new(&iso, z, Layout::odd(b.harmonics)?, b.samples)?;
            let c = c.as_array();
            if c.nrows() != n || c.ncols() != mhb.len() {
                return Err(PyValueError::new_err(format!(
                    "coefficients must have shape ({n}, {}), got ({}, {})",
                    mhb.len(),
                    c.nrows(),
                    c.ncols()
                )));
            }
            let q: Vec<f64> = c.iter().copied().collect();
            let bal = design::MhbMetrics { mhb: &mhb, q: &q };
            py.detach(|| design::metrics(&bal, window, &v, gradients))?
        }
    };
    let gs = (N_METRICS, N_PARAMS);
    let g = m.gradients.map(|g| array2(py, gs, g.concat()));
    Ok((m.values.to_vec().into_pyarray(py), g.transpose()?))
}
