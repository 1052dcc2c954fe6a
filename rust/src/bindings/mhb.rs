//! Bindings of the multi-harmonic balance (AFT): residual + Jacobian, Hill, sampling check and
//! the whole continuation (a dict of numpy arrays).

use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use super::hb::{set_summary, PyOptions};
use super::{poll_signals, slice, PyIsolator};
use crate::cont::RunBranch;
use crate::mhb::continuation::MhbContinuation;
use crate::mhb::{hill_floquet, Layout, Mhb};

type C = (f64, f64);
/// The AFT set-up as Python passes it: (highest harmonic, full set?, samples per period).
type Aft = (usize, bool, usize);
/// A special point as (kind, coefficients [m], omega [rad/s], index, smooth, refined).
type Special = (&'static str, Vec<f64>, f64, usize, bool, bool);
type Arr1<'py> = Bound<'py, PyArray1<f64>>;
type Arr2<'py> = Bound<'py, PyArray2<f64>>;

fn layout(harmonics: usize, full: bool) -> PyResult<Layout> {
    Ok(if full {
        Layout::full(harmonics)?
    } else {
        Layout::odd(harmonics)?
    })
}

fn build(iso: PyIsolator, z: f64, harmonics: usize, full: bool, samples: usize) -> PyResult<Mhb> {
    let iso = iso.core()?;
    Ok(Mhb::new(&iso, z, layout(harmonics, full)?, samples)?)
}

fn mat<'py>(py: Python<'py>, m: &nalgebra::DMatrix<f64>) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let rows: Vec<Vec<f64>> = (0..m.nrows())
        .map(|i| (0..m.ncols()).map(|j| m[(i, j)]).collect())
        .collect();
    PyArray2::from_vec2(py, &rows)
        .map_err(|e| pyo3::exceptions::PyValueError::new_err(e.to_string()))
}

/// (R [N], dR/d(q, omega) (n, n+1), stuck) at coefficients q [m] and omega [rad/s];
/// `aft = (harmonics, full, samples)`.
#[pyfunction]
fn mhb_residual<'py>(
    py: Python<'py>,
    iso: PyIsolator,
    z: f64,
    q: PyReadonlyArray1<'py, f64>,
    omega: f64,
    aft: Aft,
) -> PyResult<(Arr1<'py>, Arr2<'py>, bool)> {
    let (harmonics, full, samples) = aft;
    let mhb = build(iso, z, harmonics, full, samples)?;
    let e = mhb.eval(slice(&q, "q")?, omega)?;
    Ok((
        e.r.iter().copied().collect::<Vec<_>>().into_pyarray(py),
        mat(py, &e.jac)?,
        e.stuck,
    ))
}

/// Element force samples F_j [N] over one period and dF_j/dq (N, n).
#[pyfunction]
fn mhb_march<'py>(
    py: Python<'py>,
    iso: PyIsolator,
    z: f64,
    q: PyReadonlyArray1<'py, f64>,
    harmonics: usize,
    full: bool,
    samples: usize,
) -> PyResult<(Arr1<'py>, Arr2<'py>)> {
    let mhb = build(iso, z, harmonics, full, samples)?;
    let q = slice(&q, "q")?;
    if q.len() != mhb.len() {
        return Err(pyo3::exceptions::PyValueError::new_err(format!(
            "q has {} coefficients; the layout needs {}",
            q.len(),
            mhb.len()
        )));
    }
    let mr = mhb.march(q);
    Ok((mr.f.into_pyarray(py), mat(py, &mr.dfdq)?))
}

/// max |R| with 2N samples at q over kv Z; `aft = (harmonics, full, samples)`.
#[pyfunction]
fn mhb_sampling_error(
    iso: PyIsolator,
    z: f64,
    q: PyReadonlyArray1<'_, f64>,
    omega: f64,
    aft: Aft,
) -> PyResult<f64> {
    let (harmonics, full, samples) = aft;
    let mhb = build(iso, z, harmonics, full, samples)?;
    Ok(mhb.sampling_error(slice(&q, "q")?, omega)?)
}

/// Hill: (two exponents [1/s], accuracy indicator, spectrum [1/s]) from a Jacobian on the
/// layout (full = True for the full set).
#[pyfunction]
fn mhb_hill(
    jac: numpy::PyReadonlyArray2<'_, f64>,
    m: f64,
    c: f64,
    omega: f64,
    harmonics: usize,
    full: bool,
) -> PyResult<([C; 2], f64, Vec<C>)> {
    let lay = layout(harmonics, full)?;
    let a = jac.as_array();
    let j = nalgebra::DMatrix::from_fn(a.nrows(), a.ncols(), |i, k| a[(i, k)]);
    let f = hill_floquet(&lay, &j, m, c, omega)?;
    let cc = |z: &num_complex::Complex64| (z.re, z.im);
    Ok((
        f.exponents.map(|z| cc(&z)),
        f.accuracy,
        f.spectrum.iter().map(cc).collect(),
    ))
}

/// The dict of a multi-harmonic branch `$br` (of `MhbPoint`s or `RatchetPoint`s, which share
/// these field names): coefficients `q` [m] per point, the per-point columns and the special
/// points; the caller adds its own columns and the summary.
macro_rules! branch_dict {
    ($py:expr, $br:expr) => {{
        let py = $py;
        let p = &$br.points;
        let n = p.first().map(|x| x.q.len()).unwrap_or(0);
        let out = PyDict::new(py);
        let q: Vec<Vec<f64>> = p.iter().map(|x| x.q.clone()).collect();
        let qa = if q.is_empty() {
            PyArray2::zeros(py, [0, n], false)
        } else {
            PyArray2::from_vec2(py, &q)
                .map_err(|e| pyo3::exceptions::PyValueError::new_err(e.to_string()))?
        };
        macro_rules! col {
            ($f:expr) => {
                p.iter().map($f).collect::<Vec<f64>>().into_pyarray(py)
            };
        }
        out.set_item("q", qa)?;
        out.set_item("omega", col!(|x| x.omega))?;
        out.set_item("domega_ds", col!(|x| x.t[n]))?;
        out.set_item("x_pp", col!(|x| x.x_pp))?;
        out.set_item("u_pp", col!(|x| x.u_pp))?;
        out.set_item("u_half_range", col!(|x| x.u_half_range))?;
        out.set_item("max_re", col!(|x| x.max_re))?;
        out.set_item("hill_accuracy", col!(|x| x.hill_accuracy))?;
        out.set_item("hill_accuracy_dominant", col!(|x| x.hill_accuracy_dominant))?;
        out.set_item("aft_error", col!(|x| x.aft_error))?;
        out.set_item("floquet1_re", col!(|x| x.floquet[0].re))?;
        out.set_item("floquet1_im", col!(|x| x.floquet[0].im))?;
        out.set_item("floquet2_re", col!(|x| x.floquet[1].re))?;
        out.set_item("floquet2_im", col!(|x| x.floquet[1].im))?;
        let stuck: Vec<bool> = p.iter().map(|x| x.stuck).collect();
        out.set_item("stuck", stuck.into_pyarray(py))?;
        let iterations: Vec<i64> = p.iter().map(|x| x.iterations as i64).collect();
        out.set_item("iterations", iterations.into_pyarray(py))?;
        let special: Vec<Special> = $br
            .special
            .iter()
            .map(|s| {
                (
                    s.kind.name(),
                    s.q.clone(),
                    s.omega,
                    s.index,
                    s.smooth,
                    s.refined,
                )
            })
            .collect();
        out.set_item("special", special)?;
        out
    }};
}

/// The whole multi-harmonic continuation on the window (w_min, w_max) [rad/s];
/// `aft = (harmonics, full, samples)`, `hill`: Hill stability per point.
#[pyfunction]
fn mhb_continue<'py>(
    py: Python<'py>,
    iso: PyIsolator,
    z: f64,
    window: (f64, f64),
    options: PyOptions,
    aft: Aft,
    hill: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let (harmonics, full, samples) = aft;
    let mhb = build(iso, z, harmonics, full, samples)?;
    let samples = mhb.samples();
    let opt = options.core(mhb.isolator(), window, hill);
    let br = py.detach(|| MhbContinuation::run_with_check(mhb, &opt, &mut poll_signals))?;
    let out = branch_dict!(py, br);
    set_summary(py, &out, &br, Some(samples))?;
    Ok(out)
}

/// The steady ratchet (the isolator's static load through the contact and its payload
/// mismatch) continued on the window (w_min, w_max) [rad/s] with the full harmonic set 0..=H;
/// `aft = (harmonics, samples)`. The dict of `mhb_continue` plus `drift_per_cycle` [m] and
/// `level` [m] (the slider level unknown); `q` has a zero mean.
#[pyfunction]
fn ratchet_continue<'py>(
    py: Python<'py>,
    iso: PyIsolator,
    z: f64,
    window: (f64, f64),
    options: PyOptions,
    aft: (usize, usize),
    hill: bool,
) -> PyResult<Bound<'py, PyDict>> {
    use crate::mhb::ratchet::{Ratchet, RatchetContinuation, RatchetPoint};
    let (harmonics, samples) = aft;
    let mhb = build(iso, z, harmonics, true, samples)?;
    let samples = mhb.samples();
    let opt = options.core(mhb.isolator(), window, hill);
    let core = *mhb.isolator();
    let pr = Ratchet::new(mhb, core.static_load, core.payload_mismatch)?;
    let br = py.detach(|| RatchetContinuation::run_with_check(pr, &opt, &mut poll_signals))?;
    let out = branch_dict!(py, br);
    let col = |f: &dyn Fn(&RatchetPoint) -> f64| {
        br.points
            .iter()
            .map(f)
            .collect::<Vec<f64>>()
            .into_pyarray(py)
    };
    out.set_item("drift_per_cycle", col(&|x| x.delta))?;
    out.set_item("level", col(&|x| x.level))?;
    set_summary(py, &out, &br, Some(samples))?;
    Ok(out)
}

/// The documented sample-count rule N(H).
#[pyfunction]
fn mhb_default_samples(harmonics: usize) -> usize {
    crate::mhb::default_samples(harmonics)
}

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(mhb_residual, m)?)?;
    m.add_function(wrap_pyfunction!(mhb_march, m)?)?;
    m.add_function(wrap_pyfunction!(mhb_sampling_error, m)?)?;
    m.add_function(wrap_pyfunction!(mhb_hill, m)?)?;
    m.add_function(wrap_pyfunction!(mhb_continue, m)?)?;
    m.add_function(wrap_pyfunction!(ratchet_continue, m)?)?;
    m.add_function(wrap_pyfunction!(mhb_default_samples, m)?)?;
    Ok(())
}
