# Type stubs of the Rust extension module qzsfric._core (thin wrappers; see rust/src/bindings).
# A read-only field of a result pyclass (a pyo3 getter) is stated as `name: Final[type]`; the
# argument types the core reads from Python objects are Protocols with read-only properties.
from collections.abc import Sequence
from typing import Final, Protocol, TypedDict, final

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
    "HbBranch",
    "IntegrationError",
    "InternalError",
    "McChunk",
    "MhbBranch",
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
    s0: Final[float]
    f_lo: Final[float]
    f_hi: Final[float]
    fs: Final[float]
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
    accepted: Final[int]
    rejected: Final[int]
    rhs_evals: Final[int]
    stick_to_slip: Final[int]
    slip_to_stick: Final[int]
    kept: Final[int]
    events: Final[int]
    breaks: Final[int]
    slip_time: Final[float]
    high_order: Final[int]
    handed: Final[int]

@final
class Summary:
    n: Final[int]
    mean_acc: Final[float]
    rms_acc: Final[float]
    mean_u: Final[float]
    rms_u: Final[float]
    max_abs_x: Final[float]
    max_abs_u: Final[float]
    max_abs_force: Final[float]
    x1: Final[float]
    u1: Final[float]
    slip_fraction: Final[float]
    work_in: Final[float]
    dissipated_viscous: Final[float]
    dissipated_friction: Final[float]
    energy_start: Final[float]
    energy_end: Final[float]
    drift: Final[float]
    drift_time: Final[float]
    mean_x: Final[float]
    static_work: Final[float]

@final
class Trajectory:
    t: Final[_Arr]
    x: Final[_Arr]
    u: Final[_Arr]
    v: Final[_Arr]
    w: Final[_Arr]
    force: Final[_Arr]
    acc: Final[_Arr]
    slipping: Final[NDArray[np.bool_]]

@final
class Events:
    t: Final[_Arr]
    u: Final[_Arr]
    v: Final[_Arr]
    from_mode: Final[NDArray[np.int8]]
    to_mode: Final[NDArray[np.int8]]

@final
class SweepSteps:
    omega: Final[_Arr]
    x_max: Final[_Arr]
    u_max: Final[_Arr]
    x1: Final[_Arr]
    u1: Final[_Arr]
    x_half_pp: Final[_Arr]
    x_mean: Final[_Arr]
    drift_per_cycle: Final[_Arr]
    cycles: Final[_Arr]
    events: Final[_Arr]
    slipped: Final[NDArray[np.bool_]]

@final
class SweepHistory:
    t: Final[_Arr]
    omega: Final[_Arr]
    u: Final[_Arr]
    x: Final[_Arr]
    w: Final[_Arr]
    force: Final[_Arr]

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

@final
class HbBranch:
    """A single-harmonic branch; numpy arrays built once, one per column."""

    xs: Final[_Arr]
    xc: Final[_Arr]
    omega: Final[_Arr]
    u: Final[_Arr]
    domega_ds: Final[_Arr]
    max_re: Final[_Arr]
    floquet1_re: Final[_Arr]
    floquet1_im: Final[_Arr]
    floquet2_re: Final[_Arr]
    floquet2_im: Final[_Arr]
    kink: Final[NDArray[np.bool_]]
    iterations: Final[NDArray[np.int64]]
    # (kind, Xs, Xc, omega, U, index, smooth, refined)
    special: Final[list[tuple[str, float, float, float, float, int, bool, bool]]]
    status: Final[str]
    message: Final[str]
    omega_scale: Final[float]
    stats: Final[_Stats]

def hb_continue(
    iso: _Isolator, z: float, window: tuple[float, float], options: _ContinuationOptions
) -> HbBranch: ...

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

@final
class MhbBranch:
    """A multi-harmonic (or steady-ratchet) branch; numpy arrays built once, one per column."""

    q: Final[_Arr]  # (n_points, n) coefficients of x [m]
    omega: Final[_Arr]
    domega_ds: Final[_Arr]
    x_pp: Final[_Arr]
    u_pp: Final[_Arr]
    u_half_range: Final[_Arr]
    max_re: Final[_Arr]
    hill_accuracy: Final[_Arr]
    hill_accuracy_dominant: Final[_Arr]
    aft_error: Final[_Arr]
    floquet1_re: Final[_Arr]
    floquet1_im: Final[_Arr]
    floquet2_re: Final[_Arr]
    floquet2_im: Final[_Arr]
    stuck: Final[NDArray[np.bool_]]
    iterations: Final[NDArray[np.int64]]
    # (kind, coefficients [m], omega, index, smooth, refined)
    special: Final[list[tuple[str, list[float], float, int, bool, bool]]]
    status: Final[str]
    message: Final[str]
    omega_scale: Final[float]
    samples: Final[int]
    stats: Final[_MhbStats]
    # ratchet branch only (None from mhb_continue): m per cycle (0 where stuck, negative =
    # sinking) and the slider level unknown [m]
    drift_per_cycle: Final[_Arr | None]
    level: Final[_Arr | None]

def mhb_continue(
    iso: _Isolator,
    z: float,
    window: tuple[float, float],
    options: _ContinuationOptions,
    aft: tuple[int, bool, int],
    hill: bool,
) -> MhbBranch: ...
def mhb_default_samples(harmonics: int) -> int: ...
def ratchet_continue(
    iso: _Isolator,
    z: float,
    window: tuple[float, float],
    options: _ContinuationOptions,
    aft: tuple[int, int],
    hill: bool,
) -> MhbBranch: ...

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
    f: Final[_Arr]
    psd: Final[NDArray[np.float64]]  # (runs, frequencies)
    segments: Final[NDArray[np.int64]]
    completed: Final[NDArray[np.bool_]]
    rms_acc: Final[_Arr]
    mean_acc: Final[_Arr]
    rms_u: Final[_Arr]
    max_abs_u: Final[_Arr]
    slip_fraction: Final[_Arr]
    events: Final[_Arr]
    accepted_steps: Final[_Arr]
    rejected_steps: Final[_Arr]
    drift: Final[_Arr]
    w_q1: Final[_Arr]
    w_q2: Final[_Arr]
    w_q3: Final[_Arr]
    w_end: Final[_Arr]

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
