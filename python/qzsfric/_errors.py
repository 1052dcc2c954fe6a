"""The typed errors of qzsfric and the helpers every error message uses.

The exceptions are defined here, in Python, and raised by the Rust core through
``pyo3::import_exception!``: so they report their module as ``qzsfric`` and pickle and unpickle
to themselves with their attributes (a solver failure inside a process-pool or Dask worker
comes back as itself, not as a ``PicklingError``).
"""

from __future__ import annotations

import math
from typing import Any

__all__ = [
    "ConvergenceError",
    "IntegrationError",
    "InternalError",
    "SolverError",
    "check_omega_window",
    "fmt",
    "omega_scale_warning",
]


class SolverError(RuntimeError):
    """A numerical method failed (no convergence, step size underflow, ...)."""

    __module__ = "qzsfric"

    def __reduce__(self) -> Any:
        return (type(self), self.args, dict(self.__dict__))


class ConvergenceError(SolverError):
    """A Newton or other iteration did not converge.

    Attributes
    ----------
    omega : float or None
        Circular frequency of the failed point [rad/s] (None if not applicable).
    iterations : int or None
        Iterations taken.
    residual : float or None
        Residual norm at the last iterate.
    """

    __module__ = "qzsfric"

    def __init__(
        self,
        message: str = "",
        omega: float | None = None,
        iterations: int | None = None,
        residual: float | None = None,
    ) -> None:
        super().__init__(message)
        self.omega = omega
        self.iterations = iterations
        self.residual = residual

    def __reduce__(self) -> Any:
        msg = self.args[0] if self.args else ""
        return (type(self), (msg, self.omega, self.iterations, self.residual))


class IntegrationError(SolverError):
    """A time integration failed (step-size underflow, Zeno-like event cascade, too stiff for
    max_steps, ...).

    Attributes
    ----------
    t : float
        Time reached [s].
    h : float
        The last step size [s].
    """

    __module__ = "qzsfric"

    def __init__(self, message: str = "", t: float | None = None, h: float | None = None) -> None:
        super().__init__(message)
        self.t = t
        self.h = h

    def __reduce__(self) -> Any:
        msg = self.args[0] if self.args else ""
        return (type(self), (msg, self.t, self.h))


class InternalError(RuntimeError):
    """A failure of the machinery, not of the numerics or of the input: a thread pool that could
    not be built (e.g. the operating system refused the threads), a worker thread that
    panicked, a poisoned lock. Retrying with fewer threads may help; otherwise it is a bug."""

    __module__ = "qzsfric"

    def __reduce__(self) -> Any:
        return (type(self), self.args)


def fmt(x: Any) -> str:
    """A number as messages print it: shortest round-trip form (``repr``), scientific for tiny
    and huge magnitudes (Python switches at 1e-4 and 1e16), integers as integers, so that no
    message prints hundreds of zeros."""
    if isinstance(x, bool):
        return repr(x)
    if isinstance(x, int):
        return str(x)
    try:
        v = float(x)
    except (TypeError, ValueError):
        return repr(x)
    return repr(v)


def check_omega_window(omega: Any, name: str = "omega") -> tuple[float, float]:
    """(w_min, w_max) [rad/s] from the caller's ``omega`` pair, or a one-line ValueError that
    names the argument as the caller passed it (``omega``), its value and the allowed range."""
    try:
        w_min, w_max = (float(v) for v in omega)
    except (TypeError, ValueError) as exc:
        raise ValueError(
            f"{name} = {omega!r} is invalid: expected a pair (w_min, w_max) [rad/s]"
        ) from exc
    shown = f"({fmt(w_min)}, {fmt(w_max)})"
    if not (math.isfinite(w_min) and w_min > 0):
        raise ValueError(
            f"{name} = {shown} is invalid: its first value must be finite and > 0 "
            "(allowed range: 0 < omega[0] < omega[1] < inf [rad/s])"
        )
    if not (math.isfinite(w_max) and w_max > w_min):
        raise ValueError(
            f"{name} = {shown} is invalid: allowed range is 0 < omega[0] < omega[1] < inf "
            "[rad/s] (an increasing pair)"
        )
    return w_min, w_max


#: A window whose upper end lies below this fraction of the natural frequency omega_n looks like
#: normalised Omega = omega/omega_n values passed as omega [rad/s]. The paper's windows start at
#: Omega = 0.02 and the lowest frequency of interest to a QZS isolator (its stick-slip range) is
#: Omega ~ 0.1; a whole window below 0.05 omega_n is a quasi-static curve no one asks for on
#: purpose, while Omega values (at most ~2) fall below it for any isolator with omega_n > 40 rad/s
#: (f_n > 6.4 Hz; the paper's isolator has omega_n = 141 rad/s).
OMEGA_LOOKS_NORMALISED = 0.05


def omega_scale_warning(w_max: float, omega_n: float, name: str = "omega") -> str | None:
    """The warning text when a window (.., w_max) [rad/s] lies far below omega_n, else None."""
    if not (math.isfinite(omega_n) and omega_n > 0) or w_max >= OMEGA_LOOKS_NORMALISED * omega_n:
        return None
    return (
        f"{name} window ends at {fmt(w_max)} rad/s = {w_max / omega_n:.3g} omega_n, far below the "
        f"natural frequency omega_n = {omega_n:.6g} rad/s (below {OMEGA_LOOKS_NORMALISED} omega_n "
        f"the whole curve is quasi-static): {name} is in rad/s; for normalised Omega = "
        f"omega/omega_n values pass {name}=(Omega_min * iso.omega_n, Omega_max * iso.omega_n)"
    )
