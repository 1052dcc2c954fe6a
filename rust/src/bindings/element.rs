//! Bindings of the spring and the friction element (vectorised over amplitudes/deflections).

use numpy::{IntoPyArray, PyArray1, PyReadonlyArray1};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use super::{isolator, slice, to_pyerr, Params};
use crate::model::element::{Element, FourierMethod};

fn method(name: &str) -> PyResult<FourierMethod> {
    match name {
        "analytic" => Ok(FourierMethod::Analytic),
        "quadrature" => Ok(FourierMethod::Quadrature),
        "closed" => Ok(FourierMethod::Closed),
        other => Err(PyValueError::new_err(format!(
            "method = {other:?} is invalid: allowed values are \"analytic\", \"quadrature\", \"closed\""
        ))),
    }
}

#[pyfunction]
fn spring_force<'py>(
    py: Python<'py>,
    params: Params,
    s: PyReadonlyArray1<'py, f64>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let iso = isolator(params)?;
    let s = slice(&s, "s")?;
    Ok(s.iter()
        .map(|&v| iso.spring_force(v))
        .collect::<Vec<_>>()
        .into_pyarray(py))
}

#[pyfunction]
fn stiffness<'py>(
    py: Python<'py>,
    params: Params,
    s: PyReadonlyArray1<'py, f64>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let iso = isolator(params)?;
    let s = slice(&s, "s")?;
    Ok(s.iter()
        .map(|&v| iso.stiffness(v))
        .collect::<Vec<_>>()
        .into_pyarray(py))
}

#[pyfunction]
fn slip_deflection(params: Params) -> PyResult<f64> {
    let iso = isolator(params)?;
    Ok(Element::new(&iso).map_err(to_pyerr)?.slip_deflection())
}

/// (s_dn, s_up): the spring stretches at which the contact slips.
#[pyfunction]
fn slip_thresholds(params: Params) -> PyResult<(f64, f64)> {
    let iso = isolator(params)?;
    crate::model::element::slip_thresholds(&iso).map_err(to_pyerr)
}

/// Spring stretch at rest, g(s_rest) = -payload_mismatch.
#[pyfunction]
fn rest_point(params: Params) -> PyResult<f64> {
    let iso = isolator(params)?;
    crate::model::element::rest_point(&iso).map_err(to_pyerr)
}

type Arr<'py> = Bound<'py, PyArray1<f64>>;

/// (f_s, f_c, df_s/dU, df_c/dU) for each amplitude.
#[pyfunction]
fn fourier_coefficients<'py>(
    py: Python<'py>,
    params: Params,
    u: PyReadonlyArray1<'py, f64>,
    method_name: &str,
) -> PyResult<(Arr<'py>, Arr<'py>, Arr<'py>, Arr<'py>)> {
    let iso = isolator(params)?;
    let m = method(method_name)?;
    let el = Element::new(&iso).map_err(to_pyerr)?;
    let u = slice(&u, "U")?;
    let n = u.len();
    let (mut fs, mut fc, mut dfs, mut dfc) = (
        Vec::with_capacity(n),
        Vec::with_capacity(n),
        Vec::with_capacity(n),
        Vec::with_capacity(n),
    );
    let res: Result<(), crate::QzsError> = py.detach(|| {
        for &ui in u {
            let f = el.fourier(ui, m)?;
            fs.push(f.fs);
            fc.push(f.fc);
            dfs.push(f.dfs);
            dfc.push(f.dfc);
        }
        Ok(())
    });
    res.map_err(to_pyerr)?;
    Ok((
        fs.into_pyarray(py),
        fc.into_pyarray(py),
        dfs.into_pyarray(py),
        dfc.into_pyarray(py),
    ))
}

/// Steady-loop force at phases psi of u = U sin psi.
#[pyfunction]
fn loop_force<'py>(
    py: Python<'py>,
    params: Params,
    u: f64,
    psi: PyReadonlyArray1<'py, f64>,
) -> PyResult<Arr<'py>> {
    let iso = isolator(params)?;
    let el = Element::new(&iso).map_err(to_pyerr)?;
    let psi = slice(&psi, "psi")?;
    Ok(psi
        .iter()
        .map(|&p| el.loop_force(u, p))
        .collect::<Vec<_>>()
        .into_pyarray(py))
}

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(spring_force, m)?)?;
    m.add_function(wrap_pyfunction!(stiffness, m)?)?;
    m.add_function(wrap_pyfunction!(slip_deflection, m)?)?;
    m.add_function(wrap_pyfunction!(slip_thresholds, m)?)?;
    m.add_function(wrap_pyfunction!(rest_point, m)?)?;
    m.add_function(wrap_pyfunction!(fourier_coefficients, m)?)?;
    m.add_function(wrap_pyfunction!(loop_force, m)?)?;
    Ok(())
}
