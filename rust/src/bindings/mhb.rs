//! Bindings of the multi-harmonic balance (AFT): residual + Jacobian, Hill, sampling check and
//! the whole continuation (an `MhbBranch` of numpy arrays).

use numpy::{IntoPyArray, PyArray2, PyReadonlyArray1};
use pyo3::prelude::*;

use super::hb::{branch_columns, continuation_binding, BranchColumns, Col};
use super::{column, pair, poll_signals, result_class, slice, Arr1, Arr2, C};
use crate::cont::RunBranch;
use crate::mhb::continuation::{MhbContinuation, MhbPoint, MhbSpecial};
use crate::mhb::{hill_floquet, Layout, Mhb};
use crate::Isolator;

/// The AFT set-up as Python passes it: (highest harmonic, full set?, samples per period).
type Aft = (usize, bool, usize);
/// A special point as (kind, coefficients [m], omega [rad/s], index, smooth, refined).
type Special = (&'static str, Vec<f64>, f64, usize, bool, bool);

fn layout(harmonics: usize, full: bool) -> PyResult<Layout> {
    Ok(if full {
        Layout::full(harmonics)?
    } else {
        Layout::odd(harmonics)?
    })
}

fn build(iso: Isolator, z: f64, aft: Aft) -> PyResult<Mhb> {
    let (harmonics, full, samples) = aft;
    Ok(Mhb::new(&iso, z, layout(harmonics, full)?, samples)?)
}

/// The 2-d array of `shape` whose rows are read one after the other from `flat`.
pub(crate) fn array2(py: Python<'_>, shape: (usize, usize), flat: Vec<f64>) -> PyResult<Arr2<'_>> {
    let a = numpy::ndarray::Array2::from_shape_vec(shape, flat)
        .map_err(|e| crate::QzsError::internal("result array", e.to_string()))?;
    Ok(PyArray2::from_owned_array(py, a))
}

fn mat<'py>(py: Python<'py>, m: &nalgebra::DMatrix<f64>) -> PyResult<Arr2<'py>> {
    array2(py, m.shape(), m.transpose().as_slice().to_vec())
}

/// (R [N], dR/d(q, omega) (n, n+1), stuck) at coefficients q [m] and omega [rad/s];
/// `aft = (harmonics, full, samples)`.
#[pyfunction]
pub(super) fn mhb_residual<'py>(
    py: Python<'py>,
    iso: Isolator,
    z: f64,
    q: PyReadonlyArray1<'py, f64>,
    omega: f64,
    aft: Aft,
) -> PyResult<(Arr1<'py>, Arr2<'py>, bool)> {
    let mhb = build(iso, z, aft)?;
    let e = mhb.eval(slice(&q, "q")?, omega)?;
    Ok((
        e.r.iter().copied().collect::<Vec<_>>().into_pyarray(py),
        mat(py, &e.jac)?,
        e.stuck,
    ))
}

/// Element force samples F_j [N] over one period and dF_j/dq (N, n).
#[pyfunction]
pub(super) fn mhb_march<'py>(
    py: Python<'py>,
    iso: Isolator,
    z: f64,
    q: PyReadonlyArray1<'py, f64>,
    harmonics: usize,
    full: bool,
    samples: usize,
) -> PyResult<(Arr1<'py>, Arr2<'py>)> {
    let mhb = build(iso, z, (harmonics, full, samples))?;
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
pub(super) fn mhb_sampling_error(
    iso: Isolator,
    z: f64,
    q: PyReadonlyArray1<'_, f64>,
    omega: f64,
    aft: Aft,
) -> PyResult<f64> {
    let mhb = build(iso, z, aft)?;
    Ok(mhb.sampling_error(slice(&q, "q")?, omega)?)
}

/// Orbits as Python passes them: coefficients (n_points, n) [m], omega [rad/s], drift per cycle
/// [m] and the slider at theta = 0 [m].
type Orbits<'py> = (
    numpy::PyReadonlyArray2<'py, f64>,
    PyReadonlyArray1<'py, f64>,
    PyReadonlyArray1<'py, f64>,
    PyReadonlyArray1<'py, f64>,
);

/// Floquet multipliers (n_points, 2) as (real parts, imaginary parts) of the orbits with
/// coefficients `q` (n_points, n) [m], frequencies `omega` [rad/s] and drifts per cycle `delta`
/// [m] and sliders `w0` [m] at theta = 0 (that of a stuck orbit; any for a slipping one), from
/// the variational equation of the element's stick and slip phases on `steps` intervals per
/// period (`mhb::floquet`); the thresholds of the isolator's static load on the full set.
#[pyfunction]
pub(super) fn mhb_monodromy<'py>(
    py: Python<'py>,
    iso: Isolator,
    z: f64,
    orbits: Orbits<'py>,
    aft: Aft,
    steps: usize,
) -> PyResult<(Arr2<'py>, Arr2<'py>)> {
    let (q, omega, delta, w0) = orbits;
    let mut mhb = build(iso, z, aft)?;
    if aft.1 && iso.static_load != 0.0 && iso.slip_force.is_finite() {
        mhb = mhb.with_static_load(iso.static_load)?;
    }
    let (qa, w, d) = (
        q.as_array(),
        slice(&omega, "omega")?,
        slice(&delta, "delta")?,
    );
    let w0 = slice(&w0, "w0")?;
    let n = w.len();
    if qa.nrows() != n || d.len() != n || w0.len() != n || qa.ncols() != mhb.len() {
        return Err(pyo3::exceptions::PyValueError::new_err(format!(
            "q must be (len(omega), {}), delta and w0 of len(omega) = {n}; got q {:?}, delta \
             {}, w0 {}",
            mhb.len(),
            qa.shape(),
            d.len(),
            w0.len()
        )));
    }
    let rows: Vec<Vec<f64>> = qa.rows().into_iter().map(|r| r.to_vec()).collect();
    let mu = py.detach(|| {
        (0..n)
            .map(|i| {
                crate::mhb::floquet::monodromy_multipliers(
                    &mhb,
                    &rows[i],
                    (d[i], w0[i]),
                    w[i],
                    steps,
                )
            })
            .collect::<crate::error::Result<Vec<_>>>()
    })?;
    let re = mu.iter().flat_map(|m| [m[0].re, m[1].re]).collect();
    let im = mu.iter().flat_map(|m| [m[0].im, m[1].im]).collect();
    Ok((array2(py, (n, 2), re)?, array2(py, (n, 2), im)?))
}

/// Hill: (two exponents [1/s], accuracy indicator, spectrum [1/s]) from a Jacobian on the
/// layout (full = True for the full set).
#[pyfunction]
pub(super) fn mhb_hill(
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
    Ok((
        f.exponents.map(|z| pair(&z)),
        f.accuracy,
        f.spectrum.iter().map(pair).collect(),
    ))
}

result_class! {
    /// A multi-harmonic branch (of `mhb_continue` or `ratchet_continue`) as Python reads it,
    /// with the [`BranchColumns`]: `q` (n_points, n): coefficients of x [m] in layout order;
    /// `x_pp`, `u_pp`, `u_half_range` [m]; `slip_phases` per period; `kink`: the corners
    /// inserted at the slip onset/end;
    /// `special` as (kind, coefficients [m], omega [rad/s], index, smooth, refined);
    /// `drift_per_cycle` [m] and `level` [m] only on the ratchet branch.
    #[pyclass(module = "qzsfric._core", frozen, get_all, extends = BranchColumns)]
    MhbBranch<X>(
        q: Py<PyArray2<f64>>,
        special: Vec<Special>,
        samples: usize,
        drift_per_cycle: Option<Col>,
        level: Option<Col>
    ) from [MhbPoint<X>] as x {
        x_pp: f64,
        u_pp: f64,
        u_half_range: f64,
        hill_accuracy: f64,
        hill_accuracy_dominant: f64,
        aft_error: f64,
        stuck: bool,
        slip_phases: i64 = x.slip_phases as i64,
        kink: bool = x.corner.is_some(),
    }
}

/// The [`MhbBranch`] of `br` (of `MhbPoint`s or `RatchetPoint`s) with `samples` per period,
/// with the ratchet columns `drift_per_cycle` and `level` (`None` off the ratchet branch).
fn mhb_branch<X>(
    py: Python<'_>,
    br: &crate::cont::Branch<MhbPoint<X>, MhbSpecial>,
    samples: usize,
    ratchet: Option<(Col, Col)>,
) -> PyResult<Py<MhbBranch>> {
    let p = &br.points;
    let n = p.first().map(|x| x.q.len()).unwrap_or(0);
    let flat = p.iter().flat_map(|x| x.q.clone()).collect();
    let q = array2(py, (p.len(), n), flat)?;
    let f = |x: &MhbPoint<X>| (x.omega, x.t[n], x.max_re, x.floquet, x.iterations);
    let base = branch_columns(py, br, f, Some(samples))?;
    let (drift, level) = ratchet.unzip();
    let special = br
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
    let sub = MhbBranch::new(py, p, q.unbind(), special, samples, drift, level);
    Py::new(py, PyClassInitializer::from(base).add_subclass(sub))
}

continuation_binding! {
    /// The whole multi-harmonic continuation on the window (w_min, w_max) [rad/s];
    /// `aft = (harmonics, full, samples)`, `hill`: Hill stability per point.
    fn mhb_continue(py, iso, z, window, options, aft: Aft, hill: bool) -> MhbBranch {
        let mhb = build(iso, z, aft)?;
        let samples = mhb.samples();
        let opt = options.core(mhb.isolator(), window, hill);
        let br = py.detach(|| MhbContinuation::run_with_check(mhb, &opt, &mut poll_signals))?;
        mhb_branch(py, &br, samples, None)
    }
}

continuation_binding! {
    /// The steady ratchet (the isolator's static load through the contact and its payload
    /// mismatch) continued on the window (w_min, w_max) [rad/s] with the full harmonic set 0..=H;
    /// `aft = (harmonics, samples)`. The [`MhbBranch`] of `mhb_continue` with `drift_per_cycle`
    /// [m] and `level` [m] (the slider level unknown) set; `q` has a zero mean.
    fn ratchet_continue(py, iso, z, window, options, aft: (usize, usize), hill: bool) -> MhbBranch {
        use crate::mhb::ratchet::{Ratchet, RatchetContinuation};
        let mhb = build(iso, z, (aft.0, true, aft.1))?;
        let samples = mhb.samples();
        let opt = options.core(mhb.isolator(), window, hill);
        let core = *mhb.isolator();
        let pr = Ratchet::new(mhb, core.static_load, core.payload_mismatch)?;
        let br = py.detach(|| RatchetContinuation::run_with_check(pr, &opt, &mut poll_signals))?;
        let drift = column(py, &br.points, |x| x.extra.delta);
        let level = column(py, &br.points, |x| x.extra.level);
        mhb_branch(py, &br, samples, Some((drift, level)))
    }
}

/// The documented sample-count rule N(H).
#[pyfunction]
pub(super) fn mhb_default_samples(harmonics: usize) -> usize {
    crate::mhb::default_samples(harmonics)
}
