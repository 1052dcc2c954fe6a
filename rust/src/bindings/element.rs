//! Bindings of the spring and the friction element (vectorised over amplitudes/deflections).

use numpy::{IntoPyArray, PyArray1, PyReadonlyArray1};
use pyo3::prelude::*;

use super::{slice, PyIsolator};
use crate::model::element::{Element, FourierMethod};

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

#[pyfunction]
fn spring_force<'py>(
    py: Python<'py>,
    iso: PyIsolator,
    s: PyReadonlyArray1<'py, f64>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let iso = iso.core()?;
    let s = slice(&s, "s")?;
    Ok(s.iter()
        .map(|&v| iso.spring_force(v))
        .collect::<Vec<_>>()
        .into_pyarray(py))
}

#[pyfunction]
fn stiffness<'py>(
    py: Python<'py>,
    iso: PyIsolator,
    s: PyReadonlyArray1<'py, f64>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let iso = iso.core()?;
    let s = slice(&s, "s")?;
    Ok(s.iter()
        .map(|&v| iso.stiffness(v))
        .collect::<Vec<_>>()
        .into_pyarray(py))
}

#[pyfunction]
fn slip_deflection(iso: PyIsolator) -> PyResult<f64> {
    let iso = iso.core()?;
    Ok(Element::new(&iso)?.slip_deflection())
}

type Arr<'py> = Bound<'py, PyArray1<f64>>;

/// (f_s, f_c, df_s/dU, df_c/dU) for each amplitude.
#[pyfunction]
fn fourier_coefficients<'py>(
    py: Python<'py>,
    iso: PyIsolator,
    u: PyReadonlyArray1<'py, f64>,
    method: &Bound<'py, PyAny>,
) -> PyResult<(Arr<'py>, Arr<'py>, Arr<'py>, Arr<'py>)> {
    let iso = iso.core()?;
    let m = self::method(method)?;
    let el = Element::new(&iso)?;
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
    res?;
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
    iso: PyIsolator,
    u: f64,
    psi: PyReadonlyArray1<'py, f64>,
) -> PyResult<Arr<'py>> {
    let iso = iso.core()?;
    let el = Element::new(&iso)?;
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
    m.add_function(wrap_pyfunction!(fourier_coefficients, m)?)?;
    m.add_function(wrap_pyfunction!(loop_force, m)?)?;
    Ok(())
}
