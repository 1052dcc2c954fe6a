"""qzsfric: quasi-zero-stiffness vibration isolators with dry-friction damping.

A Rust core (``qzsfric._core``) with a Python front: the QZS spring and the QZS dry-friction
element (verified Fourier coefficients), harmonic balance, event-located time integration and
random-excitation Monte Carlo. All quantities are SI (m, s, N, kg, rad/s).
"""

from __future__ import annotations

from ._core import SolverError as SolverError
from ._core import __version__ as __version__
from .continuation import ContinuationOptions as ContinuationOptions
from .element import fourier_coefficients as fourier_coefficients
from .element import hysteresis_loop as hysteresis_loop
from .element import slip_deflection as slip_deflection
from .element import slip_offset as slip_offset
from .element import transition_angle as transition_angle
from .frf import FRF as FRF
from .frf import FRFWarning as FRFWarning
from .frf import SpecialPoint as SpecialPoint
from .frf import frf as frf
from .isolator import Isolator as Isolator
from .mhb import MHBFRF as MHBFRF
from .mhb import HarmonicConvergence as HarmonicConvergence
from .mhb import harmonic_convergence as harmonic_convergence
from .stability import floquet_exponents as floquet_exponents

__all__ = [
    "FRF",
    "ContinuationOptions",
    "FRFWarning",
    "HarmonicConvergence",
    "Isolator",
    "MHBFRF",
    "SpecialPoint",
    "SolverError",
    "__version__",
    "floquet_exponents",
    "fourier_coefficients",
    "frf",
    "harmonic_convergence",
    "hysteresis_loop",
    "slip_deflection",
    "slip_offset",
    "transition_angle",
]
