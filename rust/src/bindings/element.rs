//! Bindings of the spring and the friction element (vectorised over amplitudes/deflections).

use numpy::{IntoPyArray, PyReadonlyArray1};
use pyo3::prelude::*;

use super::{slice, Arr1};
use crate::model::asymmetric::{AsymElement, Harmonics};
use crate::model::element::{Element, Fourier, FourierMethod};
use crate::Isolator;

/// The Fourier method named by the caller (the one check of `method`).
fn method(obj: &Bound<'_, PyAny>) -> PyResult<FourierMethod> {
    super::choice(
        obj,
        "method",
        &[
            ("analytic", FourierMethod::Analytic),
            ("quadrature", FourierMethod::Quadrature),
            ("closed", FourierMethod::Closed),
        ],
        "\"analytic\", \"quadrature\", \"closed\"",
    )
}

/// `f` of every entry of the array `name`.
fn map<'py>(
    py: Python<'py>,
    a: &PyReadonlyArray1<'py, f64>,
    name: &str,
    f: impl Fn(f64) -> f64,
) -> PyResult<Arr1<'py>> {
    let v: Vec<f64> = slice(a, name)?.iter().map(|&x| f(x)).collect();
    Ok(v.into_pyarray(py))
}

/// The bindings `name(iso, s)`: the isolator's `name` at every spring stretch of `s` [m].
macro_rules! of_stretch {
    ($($name:ident),*) => {$(
        #[pyfunction]
        pub(super) fn $name<'py>(
            py: Python<'py>,
            iso: Isolator,
            s: PyReadonlyArray1<'py, f64>,
        ) -> PyResult<Arr1<'py>> {
            map(py, &s, "s", |v| iso.$name(v))
        }
    )*};
}
of_stretch!(spring_force, stiffness);

#[pyfunction]
pub(super) fn slip_deflection(iso: Isolator) -> PyResult<f64> {
    Ok(Element::new(&iso)?.slip_deflection())
}

/// (s_dn, s_up): the spring stretches at which the contact slips.
#[pyfunction]
pub(super) fn slip_thresholds(iso: Isolator) -> PyResult<(f64, f64)> {
    Ok(crate::model::element::slip_thresholds(&iso)?)
}

/// Spring stretch at rest, g(s_rest) = -payload_mismatch.
#[pyfunction]
pub(super) fn rest_point(iso: Isolator) -> PyResult<f64> {
    Ok(crate::model::element::rest_point(&iso)?)
}

/// (f_s, f_c, df_s/dU, df_c/dU) for each amplitude.
#[pyfunction]
pub(super) fn fourier_coefficients<'py>(
    py: Python<'py>,
    iso: Isolator,
    u: PyReadonlyArray1<'py, f64>,
    method: &Bound<'py, PyAny>,
) -> PyResult<(Arr1<'py>, Arr1<'py>, Arr1<'py>, Arr1<'py>)> {
    let m = self::method(method)?;
    let el = Element::new(&iso)?;
    let u = slice(&u, "U")?;
    let f = py.detach(|| {
        u.iter()
            .map(|&ui| el.fourier(ui, m))
            .collect::<Result<Vec<_>, _>>()
    })?;
    let col = |c: fn(&Fourier) -> f64| f.iter().map(c).collect::<Vec<_>>().into_pyarray(py);
    Ok((col(|f| f.fs), col(|f| f.fc), col(|f| f.dfs), col(|f| f.dfc)))
}

/// Steady-loop force at phases psi of u = U sin psi.
#[pyfunction]
pub(super) fn loop_force<'py>(
    py: Python<'py>,
    iso: Isolator,
    u: f64,
    psi: PyReadonlyArray1<'py, f64>,
) -> PyResult<Arr1<'py>> {
    let el = Element::new(&iso)?;
    map(py, &psi, "psi", |p| el.loop_force(u, p))
}

/// Mean, cosine and sine coefficients (flat, n x h row-major) and (d b_1/dU, d a_1/dU) of the
/// steady element force with the static load's asymmetric thresholds, for u = u0 + U sin psi.
#[pyfunction]
#[allow(clippy::type_complexity)]
pub(super) fn element_harmonics<'py>(
    py: Python<'py>,
    iso: Isolator,
    u0: f64,
    u: PyReadonlyArray1<'py, f64>,
    h: usize,
) -> PyResult<(Arr1<'py>, Arr1<'py>, Arr1<'py>, Arr1<'py>, Arr1<'py>)> {
    let el = AsymElement::new(&iso)?;
    let u = slice(&u, "U")?;
    let r = py.detach(|| {
        u.iter()
            .map(|&ui| el.harmonics(u0, ui, h))
            .collect::<Result<Vec<_>, _>>()
    })?;
    let col = |c: fn(&Harmonics) -> f64| r.iter().map(c).collect::<Vec<_>>().into_pyarray(py);
    let flat = |c: fn(&Harmonics) -> &[f64]| r.iter().flat_map(c).copied().collect::<Vec<_>>();
    Ok((
        col(|r| r.mean),
        flat(|r| &r.cos).into_pyarray(py),
        flat(|r| &r.sin).into_pyarray(py),
        col(|r| r.dfs),
        col(|r| r.dfc),
    ))
}

/// Steady-loop force at phases psi of u = u0 + U sin psi with the asymmetric thresholds.
#[pyfunction]
pub(super) fn loop_force_static<'py>(
    py: Python<'py>,
    iso: Isolator,
    u0: f64,
    u: f64,
    psi: PyReadonlyArray1<'py, f64>,
) -> PyResult<Arr1<'py>> {
    let el = AsymElement::new(&iso)?;
    map(py, &psi, "psi", |p| el.loop_force(u0, u, p))
}

/// The element coefficients at U with their analytic derivatives: (f_s, f_c, df_s/dU,
/// df_c/dU, d2f_s/dU2, d2f_c/dU2) and the partials of (f_s, f_c, df_s/dU, df_c/dU) with
/// respect to (kv, kh, a, L0, slip_force), each a list of 5; `stuck`: the stuck side.
#[pyfunction]
#[allow(clippy::type_complexity)]
pub(super) fn fourier_jet(
    iso: Isolator,
    u: f64,
    stuck: bool,
) -> PyResult<([f64; 6], [f64; 5], [f64; 5], [f64; 5], [f64; 5])> {
    let j = Element::new(&iso)?.jet(u, stuck)?;
    Ok((
        [j.f.fs, j.f.fc, j.f.dfs, j.f.dfc, j.d2fs, j.d2fc],
        j.fs_p,
        j.fc_p,
        j.dfs_p,
        j.dfc_p,
    ))
}
