# Type stubs of the Rust extension module qzsfric._core (thin wrappers; see rust/src/bindings).
from collections.abc import Sequence
from typing import Protocol, TypedDict, final

import numpy as np
from numpy.typing import NDArray

# The typed errors are the classes of qzsfric._errors (raised from Rust, re-exported here).
from ._errors import ConvergenceError as ConvergenceError
from ._errors import IntegrationError as IntegrationError
from ._errors import InternalError as InternalError
from ._errors import SolverError as SolverError

_Arr = NDArray[np.float64]

# the module's exports (pyo3 keeps __all__; stubtest checks this list against it)
__all__ = [
    "CancelToken",
    "DESIGN_METRICS",
    "DESIGN_PARAMS",
    "DesignToken",
    "ConvergenceError",
    "Events",
    "IntegrationError",
    "InternalError",
    "McChunk",
    "NoiseSpec",
    "SolverError",
    "Stats",
    "Summary",
    "SweepHistory",
    "SweepSteps",
    "Trajectory",
    "__version__",
    "branch_metrics",
    "design_map",
    "element_harmonics",
    "floquet_exponents",
    "fourier_coefficients",
    "hb_continue",
    "hb_correct",
    "hb_residual",
    "loop_force",
    "loop_force_static",
    "mc_chunk",
    "mhb_continue",
    "mhb_default_samples",
    "mhb_hill",
    "mhb_march",
    "mhb_residual",
    "mhb_sampling_error",
    "rest_point",
    "ratchet_continue",
    "simulate",
    "simulate_many",
    "simulate_summary",
    "slip_deflection",
    "slip_thresholds",
    "spring_force",
    "stepped_sine",
    "stiffness",
    "welch",
    "white_noise",
]

__version__: str

class _Isolator(Protocol):
    """What the core reads from a qzsfric.Isolator (attributes, SI units)."""

    @property
    def m(self) -> float: ...
    @property
    def kv(self) -> float: ...
    @property
    def kh(self) -> float: ...
    @property
    def a(self) -> float: ...
    @property
    def L0(self) -> float: ...
    @property
    def slip_force(self) -> float: ...
    @property
    def zeta(self) -> float: ...
    @property
    def static_load(self) -> float: ...
    @property
    def payload_mismatch(self) -> float: ...

def spring_force(iso: _Isolator, s: _Arr) -> _Arr: ...
def stiffness(iso: _Isolator, s: _Arr) -> _Arr: ...
def slip_deflection(iso: _Isolator) -> float: ...
def slip_thresholds(iso: _Isolator) -> tuple[float, float]: ...
def rest_point(iso: _Isolator) -> float: ...
def fourier_coefficients(
    iso: _Isolator, u: _Arr, method: object
) -> tuple[_Arr, _Arr, _Arr, _Arr]: ...
def loop_force(iso: _Isolator, u: float, psi: _Arr) -> _Arr: ...
def element_harmonics(
    iso: _Isolator, u0: float, u: _Arr, h: int
) -> tuple[_Arr, _Arr, _Arr, _Arr, _Arr]: ...
def loop_force_static(iso: _Isolator, u0: float, u: float, psi: _Arr) -> _Arr: ...

# random excitation (rust/src/bindings/random.rs)
@final
class NoiseSpec:
    def __new__(cls, s0: float, f_lo: float, f_hi: float, fs: float) -> NoiseSpec: ...
    @property
    def s0(self) -> float: ...
    @property
    def f_lo(self) -> float: ...
    @property
    def f_hi(self) -> float: ...
    @property
    def fs(self) -> float: ...
    def variance(self, block: int | None = None) -> float: ...

def white_noise(
    spec: NoiseSpec, n_samples: int, seed: int, run: int, block: int | None = None
) -> _Arr: ...
def welch(x: _Arr, fs: float, nperseg: int, noverlap: int) -> tuple[_Arr, _Arr, int]: ...

# time integration (rust/src/bindings/ode.rs): the arguments are read by attribute
class _HarmonicBase(Protocol):
    @property
    def Z(self) -> float: ...
    @property
    def omega(self) -> float: ...

class _SampledBase(Protocol):
    @property
    def acc(self) -> _Arr: ...
    @property
    def fs(self) -> float: ...

class _Ode(Protocol):
    @property
    def rtol(self) -> float: ...
    @property
    def atol(self) -> float: ...
    @property
    def max_step(self) -> float: ...
    @property
    def max_steps(self) -> int: ...
    @property
    def method(self) -> object: ...  # checked by the core: "auto", "dopri5" or "dop853"

class _Run(Protocol):
    @property
    def t_end(self) -> float: ...
    @property
    def fs_out(self) -> float | None: ...
    @property
    def initial(self) -> tuple[float, float, float]: ...
    @property
    def ode(self) -> _Ode: ...
    @property
    def log_events(self) -> bool: ...
    @property
    def t_stat(self) -> float: ...
    @property
    def harmonic_cycles(self) -> float: ...

class _Sweep(Protocol):
    @property
    def settle_cycles(self) -> int: ...
    @property
    def record_cycles(self) -> int: ...
    @property
    def samples_per_cycle(self) -> int: ...
    @property
    def until_converged(self) -> bool: ...
    @property
    def conv_tol(self) -> float: ...
    @property
    def max_cycles(self) -> int: ...
    @property
    def history_per_cycle(self) -> int: ...
    @property
    def ode(self) -> _Ode: ...

class _Parallel(Protocol):
    @property
    def threads(self) -> int: ...
    @property
    def lanes(self) -> int: ...

@final
class Stats:
    @property
    def accepted(self) -> int: ...
    @property
    def rejected(self) -> int: ...
    @property
    def rhs_evals(self) -> int: ...
    @property
    def stick_to_slip(self) -> int: ...
    @property
    def slip_to_stick(self) -> int: ...
    @property
    def kept(self) -> int: ...
    @property
    def events(self) -> int: ...
    @property
    def breaks(self) -> int: ...
    @property
    def slip_time(self) -> float: ...
    @property
    def high_order(self) -> int: ...
    @property
    def handed(self) -> int: ...

@final
class Summary:
    @property
    def n(self) -> int: ...
    @property
    def mean_acc(self) -> float: ...
    @property
    def rms_acc(self) -> float: ...
    @property
    def mean_u(self) -> float: ...
    @property
    def rms_u(self) -> float: ...
    @property
    def max_abs_x(self) -> float: ...
    @property
    def max_abs_u(self) -> float: ...
    @property
    def max_abs_force(self) -> float: ...
    @property
    def x1(self) -> float: ...
    @property
    def u1(self) -> float: ...
    @property
    def slip_fraction(self) -> float: ...
    @property
    def work_in(self) -> float: ...
    @property
    def dissipated_viscous(self) -> float: ...
    @property
    def dissipated_friction(self) -> float: ...
    @property
    def energy_start(self) -> float: ...
    @property
    def energy_end(self) -> float: ...
    @property
    def drift(self) -> float: ...
    @property
    def drift_time(self) -> float: ...
    @property
    def mean_x(self) -> float: ...
    @property
    def static_work(self) -> float: ...

@final
class Trajectory:
    @property
    def t(self) -> _Arr: ...
    @property
    def x(self) -> _Arr: ...
    @property
    def u(self) -> _Arr: ...
    @property
    def v(self) -> _Arr: ...
    @property
    def w(self) -> _Arr: ...
    @property
    def force(self) -> _Arr: ...
    @property
    def acc(self) -> _Arr: ...
    @property
    def slipping(self) -> NDArray[np.bool_]: ...

@final
class Events:
    @property
    def t(self) -> _Arr: ...
    @property
    def u(self) -> _Arr: ...
    @property
    def v(self) -> _Arr: ...
    @property
    def from_mode(self) -> NDArray[np.int8]: ...
    @property
    def to_mode(self) -> NDArray[np.int8]: ...

@final
class SweepSteps:
    @property
    def omega(self) -> _Arr: ...
    @property
    def x_max(self) -> _Arr: ...
    @property
    def u_max(self) -> _Arr: ...
    @property
    def x1(self) -> _Arr: ...
    @property
    def u1(self) -> _Arr: ...
    @property
    def x_half_pp(self) -> _Arr: ...
    @property
    def x_mean(self) -> _Arr: ...
    @property
    def drift_per_cycle(self) -> _Arr: ...
    @property
    def cycles(self) -> _Arr: ...
    @property
    def events(self) -> _Arr: ...
    @property
    def slipped(self) -> NDArray[np.bool_]: ...

@final
class SweepHistory:
    @property
    def t(self) -> _Arr: ...
    @property
    def omega(self) -> _Arr: ...
    @property
    def u(self) -> _Arr: ...
    @property
    def x(self) -> _Arr: ...
    @property
    def w(self) -> _Arr: ...
    @property
    def force(self) -> _Arr: ...

def simulate(
    iso: _Isolator, exc: _HarmonicBase | _SampledBase, run: _Run
) -> tuple[Trajectory, Stats, Events]: ...
def simulate_summary(
    iso: _Isolator, exc: _HarmonicBase | _SampledBase, run: _Run
) -> tuple[Summary, Stats]: ...
def stepped_sine(
    iso: _Isolator, z: float, omegas: _Arr, sweep: _Sweep
) -> tuple[SweepSteps, Stats, SweepHistory]: ...
def simulate_many(
    iso: _Isolator,
    excs: Sequence[_HarmonicBase | _SampledBase],
    run: _Run,
    summary: bool,
    parallel: _Parallel,
) -> list[tuple[Trajectory | Summary, Stats]]: ...

_Jac = list[list[float]]
_C = tuple[float, float]

def hb_residual(
    iso: _Isolator, z: float, xs: float, xc: float, omega: float, side: object
) -> tuple[list[float], _Jac, float]: ...
def hb_correct(
    iso: _Isolator,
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
    step_tol: float | None
    tol_res: float | None
    tol_step: float
    aft_check: bool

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
    iso: _Isolator, z: float, window: tuple[float, float], options: _ContinuationOptions
) -> _HbBranch: ...

# multi-harmonic balance (AFT), rust/src/bindings/mhb.rs
# aft = (harmonics, full, samples)
def mhb_residual(
    iso: _Isolator, z: float, q: _Arr, omega: float, aft: tuple[int, bool, int]
) -> tuple[_Arr, _Arr, bool]: ...
def mhb_march(
    iso: _Isolator, z: float, q: _Arr, harmonics: int, full: bool, samples: int
) -> tuple[_Arr, _Arr]: ...
def mhb_sampling_error(
    iso: _Isolator, z: float, q: _Arr, omega: float, aft: tuple[int, bool, int]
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
    iso: _Isolator,
    z: float,
    window: tuple[float, float],
    options: _ContinuationOptions,
    aft: tuple[int, bool, int],
    hill: bool,
) -> _MhbBranch: ...
def mhb_default_samples(harmonics: int) -> int: ...

class _RatchetBranch(_MhbBranch):
    drift_per_cycle: _Arr  # m per cycle (0 where stuck, negative = sinking)
    level: _Arr  # slider level unknown [m]

def ratchet_continue(
    iso: _Isolator,
    z: float,
    window: tuple[float, float],
    options: _ContinuationOptions,
    aft: tuple[int, int],
    hill: bool,
) -> _RatchetBranch: ...

@final
class CancelToken:
    def __new__(cls) -> CancelToken: ...
    def cancel(self) -> None: ...
    def done(self) -> int: ...
    def is_cancelled(self) -> bool: ...

class _Campaign(Protocol):
    """What the core reads from a Monte Carlo campaign's settings (attributes, SI units)."""

    @property
    def S0(self) -> float: ...
    @property
    def band(self) -> tuple[float, float]: ...
    @property
    def duration(self) -> float: ...
    @property
    def fs(self) -> float: ...
    @property
    def seed(self) -> int: ...
    @property
    def nperseg(self) -> int: ...
    @property
    def noverlap(self) -> int: ...
    @property
    def rtol(self) -> float: ...
    @property
    def atol(self) -> float: ...
    @property
    def transient(self) -> float: ...

@final
class McChunk:
    @property
    def f(self) -> _Arr: ...
    @property
    def psd(self) -> NDArray[np.float64]: ...  # (runs, frequencies)
    @property
    def segments(self) -> NDArray[np.int64]: ...
    @property
    def completed(self) -> NDArray[np.bool_]: ...
    @property
    def rms_acc(self) -> _Arr: ...
    @property
    def mean_acc(self) -> _Arr: ...
    @property
    def rms_u(self) -> _Arr: ...
    @property
    def max_abs_u(self) -> _Arr: ...
    @property
    def slip_fraction(self) -> _Arr: ...
    @property
    def events(self) -> _Arr: ...
    @property
    def accepted_steps(self) -> _Arr: ...
    @property
    def rejected_steps(self) -> _Arr: ...
    @property
    def drift(self) -> _Arr: ...
    @property
    def w_q1(self) -> _Arr: ...
    @property
    def w_q2(self) -> _Arr: ...
    @property
    def w_q3(self) -> _Arr: ...
    @property
    def w_end(self) -> _Arr: ...

def mc_chunk(
    iso: _Isolator,
    campaign: _Campaign,
    runs: tuple[int, int],
    parallel: _Parallel,
    token: CancelToken | None = None,
) -> McChunk: ...

# design studies, rust/src/bindings/design.rs
DESIGN_METRICS: list[str]
DESIGN_PARAMS: list[str]

@final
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

class _Branch(Protocol):
    """What ``branch_metrics`` reads: one single-harmonic branch as ``qf.frf`` returns it."""

    @property
    def iso(self) -> _Isolator: ...
    @property
    def Z(self) -> float: ...
    @property
    def window(self) -> tuple[float, float]: ...
    @property
    def omega(self) -> NDArray[np.float64]: ...
    @property
    def Xs(self) -> NDArray[np.float64]: ...
    @property
    def Xc(self) -> NDArray[np.float64]: ...
    @property
    def U(self) -> NDArray[np.float64]: ...
    @property
    def stable(self) -> NDArray[np.bool_]: ...
    @property
    def stuck(self) -> NDArray[np.bool_]: ...
    @property
    def special(self) -> list[tuple[str, float, float, float, float, int, bool, bool]]: ...

def branch_metrics(
    branch: _Branch, gradients: bool
) -> tuple[NDArray[np.float64], NDArray[np.float64] | None]: ...
