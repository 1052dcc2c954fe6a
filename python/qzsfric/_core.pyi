# Type stubs of the Rust extension module qzsfric._core (thin wrappers; see rust/src/bindings).
import numpy as np
from numpy.typing import NDArray

_Params = tuple[float, float, float, float, float, float, float]
_Arr = NDArray[np.float64]

__version__: str

class SolverError(RuntimeError): ...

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
