"""qzsfric: quasi-zero-stiffness vibration isolators with dry-friction damping.

A Rust core (``qzsfric._core``) with a Python front: the QZS spring and the QZS dry-friction
element (verified Fourier coefficients), harmonic balance, event-located time integration and
random-excitation Monte Carlo. All quantities are SI (m, s, N, kg, rad/s).
"""

from __future__ import annotations

import types as _types

from ._core import __version__ as __version__
from ._design import DesignWarning as DesignWarning
from ._design import design_map as design_map
from ._errors import ConvergenceError as ConvergenceError
from ._errors import IntegrationError as IntegrationError
from ._errors import InternalError as InternalError
from ._errors import SolverError as SolverError
from ._frf import FRF as FRF
from ._frf import MHBFRF as MHBFRF
from ._frf import FRFWarning as FRFWarning
from ._frf import HarmonicConvergence as HarmonicConvergence
from ._frf import SpecialPoint as SpecialPoint
from ._frf import frf as frf
from ._frf import harmonic_convergence as harmonic_convergence
from ._optimize import DesignOptimum as DesignOptimum
from ._optimize import optimize_design as optimize_design
from ._optimize import pareto_front as pareto_front
from ._optimize import plot_pareto as plot_pareto
from ._ratchet import ratchet_free_amplitude as ratchet_free_amplitude
from .continuation import ContinuationOptions as ContinuationOptions
from .element import element_harmonics as element_harmonics
from .element import fourier_coefficients as fourier_coefficients
from .element import hysteresis_loop as hysteresis_loop
from .element import slip_deflection as slip_deflection
from .element import slip_offset as slip_offset
from .element import transition_angle as transition_angle
from .isolator import Isolator as Isolator
from .montecarlo import MonteCarloResult as MonteCarloResult
from .montecarlo import MonteCarloWarning as MonteCarloWarning
from .montecarlo import monte_carlo as monte_carlo
from .random import G0 as G0
from .random import NoiseExcitation as NoiseExcitation
from .random import g2_per_hz as g2_per_hz
from .random import psd as psd
from .random import rms as rms
from .random import white_noise as white_noise
from .stability import floquet_exponents as floquet_exponents
from .timedomain import HarmonicBase as HarmonicBase
from .timedomain import PayloadSlidesWarning as PayloadSlidesWarning
from .timedomain import Runs as Runs
from .timedomain import SampledBase as SampledBase
from .timedomain import Summary as Summary
from .timedomain import Sweep as Sweep
from .timedomain import Trajectory as Trajectory
from .timedomain import friction_force_history as friction_force_history
from .timedomain import harmonic_base as harmonic_base
from .timedomain import paper_omegas as paper_omegas
from .timedomain import sampled_base as sampled_base
from .timedomain import simulate as simulate
from .timedomain import simulate_many as simulate_many
from .timedomain import steady_hysteresis_loop as steady_hysteresis_loop
from .timedomain import stepped_sine as stepped_sine

# Public names: everything imported above except submodules (so that merging a new module
# touches one import line, not a hand-kept list).
__all__ = sorted(
    n
    for n, v in dict(globals()).items()
    if not n.startswith("_") and n != "annotations" and not isinstance(v, _types.ModuleType)
) + ["__version__"]
