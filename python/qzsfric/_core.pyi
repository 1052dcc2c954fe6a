# Type stubs of the Rust extension module qzsfric._core (thin wrappers; see rust/src/bindings).
from typing import Any

import numpy as np
from numpy.typing import NDArray

# The typed errors are the classes of qzsfric._errors (raised from Rust, re-exported here).
from ._errors import ConvergenceError as ConvergenceError
from ._errors import IntegrationError as IntegrationError
from ._errors import SolverError as SolverError

_Params = tuple[float, float, float, float, float, float, float]
_Arr = NDArray[np.float64]

__version__: str

def spring_force(params: _Params, s: _Arr) -> _Arr: ...
def stiffness(params: _Params, s: _Arr) -> _Arr: ...
def slip_deflection(params: _Params) -> float: ...
def fourier_coefficients(
    params: _Params, u: _Arr, method_name: str
) -> tuple[_Arr, _Arr, _Arr, _Arr]: ...
def loop_force(params: _Params, u: float, psi: _Arr) -> _Arr: ...
def white_noise(
    s0: float,
    f_lo: float,
    f_hi: float,
    fs: float,
    n_samples: int,
    seed: int,
    run: int,
    block: int | None = None,
) -> _Arr: ...
def white_noise_variance(
    s0: float, f_lo: float, f_hi: float, fs: float, block: int | None = None
) -> float: ...
def welch(x: _Arr, fs: float, nperseg: int, noverlap: int) -> tuple[_Arr, _Arr, int]: ...

# time integration (rust/src/bindings/ode.rs); kind is "harmonic" or "sampled"
def simulate(
    params: _Params,
    kind: str,
    z: float,
    omega: float,
    acc: _Arr | None,
    fs: float,
    t_end: float,
    fs_out: float | None,
    rtol: float,
    atol: float,
    max_step: float,
    max_steps: int,
    u0: float,
    v0: float,
    w0: float,
    log_events: bool,
    method: str = ...,
) -> tuple[dict[str, Any], dict[str, Any], dict[str, Any]]: ...
def simulate_summary(
    params: _Params,
    kind: str,
    z: float,
    omega: float,
    acc: _Arr | None,
    fs: float,
    t_end: float,
    fs_out: float | None,
    t_stat: float,
    harmonic_cycles: float,
    rtol: float,
    atol: float,
    max_step: float,
    max_steps: int,
    u0: float,
    v0: float,
    w0: float,
    method: str = ...,
) -> tuple[dict[str, Any], dict[str, Any]]: ...
def stepped_sine(
    params: _Params,
    z: float,
    omegas: _Arr,
    settle_cycles: int,
    record_cycles: int,
    samples_per_cycle: int,
    until_converged: bool,
    conv_tol: float,
    max_cycles: int,
    history_per_cycle: int,
    rtol: float,
    atol: float,
    max_step: float,
    max_steps: int,
    method: str = ...,
) -> tuple[dict[str, Any], dict[str, Any], dict[str, Any]]: ...

_Jac = list[list[float]]
_C = tuple[float, float]

def hb_residual(
    params: _Params, z: float, xs: float, xc: float, omega: float, side_name: str = "auto"
) -> tuple[list[float], _Jac, float]: ...
def hb_correct(
    params: _Params,
    z: float,
    y_pred: list[float],
    tangent: list[float],
    omega_scale: float,
    max_iter: int = 12,
) -> tuple[list[float], int, bool, _Jac, float]: ...
def floquet_exponents(
    m: float, c: float, omega: float, a: list[list[float]]
) -> tuple[list[_C], list[_C]]: ...
def hb_continue(
    params: _Params,
    z: float,
    w_min: float,
    w_max: float,
    ds_initial: float,
    ds_min: float,
    ds_max: float,
    max_angle: float,
    max_points: int,
    max_iter: int,
    target_iter: int,
    omega_far: float,
    refine: bool,
) -> dict[str, Any]: ...

# multi-harmonic balance (AFT), rust/src/bindings/mhb.rs
def mhb_residual(
    params: _Params, z: float, q: _Arr, omega: float, harmonics: int, full: bool, samples: int
) -> tuple[_Arr, _Arr, bool]: ...
def mhb_march(
    params: _Params, z: float, q: _Arr, harmonics: int, full: bool, samples: int
) -> tuple[_Arr, _Arr]: ...
def mhb_sampling_error(
    params: _Params, z: float, q: _Arr, omega: float, harmonics: int, full: bool, samples: int
) -> float: ...
def mhb_hill(
    jac: _Arr, m: float, c: float, omega: float, harmonics: int, full: bool
) -> tuple[list[_C], float, list[_C]]: ...
def mhb_continue(
    params: _Params,
    z: float,
    w_min: float,
    w_max: float,
    ds_initial: float,
    ds_min: float,
    ds_max: float,
    max_angle: float,
    max_points: int,
    max_iter: int,
    target_iter: int,
    omega_far: float,
    refine: bool,
    harmonics: int,
    full: bool,
    samples: int,
    hill: bool,
) -> dict[str, Any]: ...
def mhb_default_samples(harmonics: int) -> int: ...

class CancelToken:
    def __init__(self) -> None: ...
    def cancel(self) -> None: ...
    def done(self) -> int: ...
    def is_cancelled(self) -> bool: ...

def simulate_many(
    params: _Params,
    kinds: list[str],
    zs: list[float],
    omegas: list[float],
    accs: list[NDArray[np.float64] | None],
    fss: list[float],
    t_end: float,
    fs_out: float | None,
    summary: bool,
    t_stat: float,
    harmonic_cycles: float,
    rtol: float,
    atol: float,
    max_step: float,
    max_steps: int,
    u0: float,
    v0: float,
    w0: float,
    threads: int,
    lanes: int,
    method: str = ...,
) -> list[tuple[dict[str, Any], dict[str, Any]]]: ...
def mc_chunk(
    params: _Params,
    s0: float,
    f_lo: float,
    f_hi: float,
    fs: float,
    duration: float,
    seed: int,
    start: int,
    stop: int,
    nperseg: int,
    noverlap: int,
    rtol: float,
    atol: float,
    transient: float,
    threads: int,
    token: CancelToken | None = None,
    lanes: int = 4,
) -> tuple[_Arr, NDArray[np.float64], list[int], tuple[_Arr, ...], list[bool]]: ...
