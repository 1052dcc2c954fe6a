# Type stubs of the Rust extension module qzsfric._core (thin wrappers; see rust/src/bindings).
from typing import Any, Protocol, TypedDict

import numpy as np
from numpy.typing import NDArray

# The typed errors are the classes of qzsfric._errors (raised from Rust, re-exported here).
from ._errors import ConvergenceError as ConvergenceError
from ._errors import IntegrationError as IntegrationError
from ._errors import SolverError as SolverError

# (m, kv, kh, a, L0, slip_force, zeta, static_load, payload_mismatch)
_Params = tuple[float, float, float, float, float, float, float, float, float]
_Arr = NDArray[np.float64]

__version__: str

def spring_force(params: _Params, s: _Arr) -> _Arr: ...
def stiffness(params: _Params, s: _Arr) -> _Arr: ...
def slip_deflection(params: _Params) -> float: ...
def slip_thresholds(params: _Params) -> tuple[float, float]: ...
def rest_point(params: _Params) -> float: ...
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

class _ContinuationOptions(Protocol):
    """What the continuation reads from its ``options`` argument (attributes)."""

    ds_initial: float
    ds_min: float
    ds_max: float
    max_angle: float
    max_points: int
    max_iter: int
    target_iter: int
    omega_far: float | None
    refine: bool

class _Stats(TypedDict):
    steps_accepted: int
    steps_rejected: int
    newton_iterations: int
    refine_evaluations: int

class _HbBranch(TypedDict):
    xs: _Arr
    xc: _Arr
    omega: _Arr
    u: _Arr
    domega_ds: _Arr
    max_re: _Arr
    floquet1_re: _Arr
    floquet1_im: _Arr
    floquet2_re: _Arr
    floquet2_im: _Arr
    kink: NDArray[np.bool_]
    iterations: NDArray[np.int64]
    # (kind, Xs, Xc, omega, U, index, smooth, refined)
    special: list[tuple[str, float, float, float, float, int, bool, bool]]
    status: str
    message: str
    omega_scale: float
    stats: _Stats

def hb_continue(
    params: _Params, z: float, window: tuple[float, float], options: _ContinuationOptions
) -> _HbBranch: ...

# multi-harmonic balance (AFT), rust/src/bindings/mhb.rs
# aft = (harmonics, full, samples)
def mhb_residual(
    params: _Params, z: float, q: _Arr, omega: float, aft: tuple[int, bool, int]
) -> tuple[_Arr, _Arr, bool]: ...
def mhb_march(
    params: _Params, z: float, q: _Arr, harmonics: int, full: bool, samples: int
) -> tuple[_Arr, _Arr]: ...
def mhb_sampling_error(
    params: _Params, z: float, q: _Arr, omega: float, aft: tuple[int, bool, int]
) -> float: ...
def mhb_hill(
    jac: _Arr, m: float, c: float, omega: float, harmonics: int, full: bool
) -> tuple[list[_C], float, list[_C]]: ...

class _MhbStats(_Stats):
    evaluations: int

class _MhbBranch(TypedDict):
    q: _Arr  # (n_points, n) coefficients of x [m]
    omega: _Arr
    domega_ds: _Arr
    x_pp: _Arr
    u_pp: _Arr
    u_half_range: _Arr
    max_re: _Arr
    hill_accuracy: _Arr
    hill_accuracy_dominant: _Arr
    aft_error: _Arr
    floquet1_re: _Arr
    floquet1_im: _Arr
    floquet2_re: _Arr
    floquet2_im: _Arr
    stuck: NDArray[np.bool_]
    iterations: NDArray[np.int64]
    # (kind, coefficients [m], omega, index, smooth, refined)
    special: list[tuple[str, list[float], float, int, bool, bool]]
    status: str
    message: str
    omega_scale: float
    samples: int
    stats: _MhbStats

def mhb_continue(
    params: _Params,
    z: float,
    window: tuple[float, float],
    options: _ContinuationOptions,
    aft: tuple[int, bool, int],
    hill: bool,
) -> _MhbBranch: ...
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

# design studies, rust/src/bindings/design.rs
DESIGN_METRICS: list[str]
DESIGN_PARAMS: list[str]

class DesignToken:
    def __init__(self) -> None: ...
    def cancel(self) -> None: ...
    def done(self) -> int: ...

def design_map(
    designs: NDArray[np.float64],
    window: tuple[float, float],
    options: _ContinuationOptions,
    gradients: bool,
    threads: int,
    token: DesignToken | None = None,
) -> tuple[
    NDArray[np.float64], NDArray[np.int64], NDArray[np.float64] | None, list[tuple[int, str]]
]: ...
def branch_metrics(
    params: _Params,
    z: float,
    window: tuple[float, float],
    omega: NDArray[np.float64],
    xs: NDArray[np.float64],
    xc: NDArray[np.float64],
    u: NDArray[np.float64],
    stable: NDArray[np.bool_],
    stuck: NDArray[np.bool_],
    special: list[tuple[str, float, float, float, float, int, bool, bool]],
    gradients: bool,
) -> tuple[NDArray[np.float64], NDArray[np.float64] | None]: ...
