"""Pseudo-arc-length continuation of the single-harmonic balance (Rust core, thin wrappers).

The whole continuation loop runs in Rust (``_core.hb_continue``): tangent predictor, Newton
corrector on the arc-length-augmented system, adaptive step (Newton iterations and tangent angle),
exact location of the slip kinks U = d (where the branch may fold non-smoothly), and refinement
of special points on the branch. A Python loop of small numpy calls costs ~30 us per step, far
above the 3 ms budget for a 400-point curve; see ``benches/bench_frf.py``.

Scaled unknowns: ``y = (Xs/Z, Xc/Z, omega/omega_scale)`` with
``omega_scale = (w_max - w_min)/10``; the residual is scaled by ``kv Z``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from types import SimpleNamespace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _core
from ._errors import check_omega_window
from .isolator import Isolator

__all__ = ["ContinuationOptions", "continue_branch", "correct", "residual"]


#: Step caps (scaled arc length) and angle limits [rad] of the two step controls, and the
#: accuracy control's target predictor distance (scaled).
DS_MAX_ANGLE = 0.06
DS_MAX_ACCURACY = 2.0
MAX_ANGLE_ANGLE = 0.035
MAX_ANGLE_ACCURACY = 0.2
STEP_TOL = 1e-2


@dataclass(frozen=True)
class ContinuationOptions:
    """Controls of the continuation (all step sizes in scaled arc length).

    Parameters
    ----------
    ds_initial, ds_min : float
        First and smallest step; ``0 < ds_min <= ds_initial <= ds_max``.
    ds_max : float or None
        Largest step (it grows with the response amplitude and outside the window); default
        ``None``: 0.06 for ``step_control="angle"``, 2.0 for ``"accuracy"``.
    max_angle : float or None
        Largest angle between successive tangents [rad] (not applied at slip kinks, where the
        branch has a corner); default ``None``: 0.035 for ``step_control="angle"``, 0.2 for
        ``"accuracy"``.
    max_points : int
        Cap on branch points; reaching it sets ``status = "point_cap"`` (never a hang).
    max_iter, target_iter : int
        Newton iterations per step: hard cap and the target of the step-size control.
    omega_far : float or None
        Stop (``status = "omega_cap"``) beyond this frequency [rad/s]; default
        ``max(50 w_max, 10 sqrt((kv + kh)/m))``.
    refine : bool
        Locate folds, stability changes and peaks on the branch (to ~1e-11 in Omega).
    step_control : {"accuracy", "angle"}
        ``"accuracy"`` (default): besides the Newton iterations and the tangent angle, the
        step keeps the distance between the tangent predictor and the corrected point near
        ``step_tol`` (about curvature ds^2 / 2, four times the chord error of the curve drawn
        through the points) and rejects steps where it exceeds ``4 step_tol``, with a large
        step cap: far fewer points on smooth stretches, the same refined special points.
        ``"angle"``: iterations and angle alone under the small cap ``ds_max = 0.06`` (the
        control before the accuracy one; denser curves).
    step_tol : float
        Target predictor distance of ``step_control="accuracy"`` (scaled units: amplitudes
        over Z, omega over (w_max - w_min) / 10); ``0 < step_tol < inf``.
    tol_res : float or None
        Newton convergence of the multi-harmonic corrector on the residual over ``kv Z``
        (max-norm); default ``None``: 1e-9. The single-harmonic closed form keeps its own.
    tol_step : float
        Newton convergence of the multi-harmonic corrector on the last step (scaled, max-norm,
        relative to ``max(1, |y|)``); default 1e-10.
    aft_check : bool
        Multi-harmonic balance: re-evaluate the residual with twice the samples at every point
        (``aft_error``); ``False`` skips it (``aft_error`` is NaN).
    """

    ds_initial: float = 0.02
    ds_min: float = 1e-9
    ds_max: float | None = None
    max_angle: float | None = None
    max_points: int = 20_000
    max_iter: int = 12
    target_iter: int = 4
    omega_far: float | None = None
    refine: bool = True
    step_control: str = "accuracy"
    step_tol: float = STEP_TOL
    tol_res: float | None = None
    tol_step: float = 1e-10
    aft_check: bool = True

    @property
    def max_angle_used(self) -> float:
        """The angle limit in force: ``max_angle``, or the default of the step control."""
        if self.max_angle is not None:
            return float(self.max_angle)
        return MAX_ANGLE_ANGLE if self.step_control == "angle" else MAX_ANGLE_ACCURACY

    @property
    def ds_max_used(self) -> float:
        """The step cap in force: ``ds_max``, or the default of the step control."""
        if self.ds_max is not None:
            return float(self.ds_max)
        return DS_MAX_ANGLE if self.step_control == "angle" else DS_MAX_ACCURACY

    def __post_init__(self) -> None:
        if self.step_control not in ("accuracy", "angle"):
            raise ValueError(
                f"step_control = {self.step_control!r} is invalid: allowed values are "
                "'accuracy' and 'angle'"
            )
        for name in ("ds_initial", "ds_min", "ds_max", "max_angle", "step_tol", "tol_step"):
            v = getattr(self, name)
            if name in ("ds_max", "max_angle") and v is None:
                continue
            if not (
                isinstance(v, (int, float))
                and not isinstance(v, bool)
                and math.isfinite(v)
                and v > 0
            ):
                raise ValueError(f"{name} = {v!r} is invalid: allowed range is 0 < {name} < inf")
        if self.tol_res is not None and not (
            isinstance(self.tol_res, (int, float))
            and math.isfinite(self.tol_res)
            and self.tol_res > 0
        ):
            raise ValueError(
                f"tol_res = {self.tol_res!r} is invalid: allowed range is 0 < tol_res < inf"
            )
        if not isinstance(self.aft_check, bool):
            raise ValueError(
                f"aft_check = {self.aft_check!r} is invalid: allowed values are True, False"
            )
        if not self.ds_min <= self.ds_initial <= self.ds_max_used:
            raise ValueError(
                f"ds_initial = {self.ds_initial!r} is invalid: allowed range is "
                f"ds_min = {self.ds_min!r} <= ds_initial <= ds_max = {self.ds_max_used!r}"
            )
        if self.max_angle is not None and self.max_angle >= 1.5:
            raise ValueError(
                f"max_angle = {self.max_angle!r} is invalid: "
                "allowed range is 0 < max_angle < 1.5 rad"
            )
        for name, lo in (("max_points", 2), ("max_iter", 2), ("target_iter", 1)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < lo:
                raise ValueError(f"{name} = {v!r} is invalid: allowed range is integers >= {lo}")
        if self.target_iter > self.max_iter:
            raise ValueError(
                f"target_iter = {self.target_iter!r} is invalid: allowed range is "
                f"1 <= target_iter <= max_iter = {self.max_iter!r}"
            )
        if self.omega_far is not None and not (
            isinstance(self.omega_far, (int, float))
            and self.omega_far > 0
            and math.isfinite(self.omega_far)
        ):
            raise ValueError(
                f"omega_far = {self.omega_far!r} is invalid: "
                "allowed range is 0 < omega_far < inf [rad/s]"
            )


def core_options_for(options: ContinuationOptions | None, w_max: float) -> SimpleNamespace:
    """The continuation options as the core reads them (one object, types fixed here; the
    defaults that depend on the step control and the far end resolved)."""
    o = options or ContinuationOptions()
    return SimpleNamespace(
        ds_initial=float(o.ds_initial),
        ds_min=float(o.ds_min),
        ds_max=o.ds_max_used,
        max_angle=o.max_angle_used,
        max_points=int(o.max_points),
        max_iter=int(o.max_iter),
        target_iter=int(o.target_iter),
        omega_far=_omega_far(w_max, o),
        refine=bool(o.refine),
        step_tol=float(o.step_tol) if o.step_control == "accuracy" else None,
        tol_res=None if o.tol_res is None else float(o.tol_res),
        tol_step=float(o.tol_step),
        aft_check=bool(o.aft_check),
    )


def _check_z(Z: Any) -> float:
    if isinstance(Z, bool) or not isinstance(Z, (int, float, np.integer, np.floating)):
        raise TypeError(f"Z must be a real number [m], got {type(Z).__name__} {Z!r}")
    z = float(Z)
    if not (math.isfinite(z) and z > 0):
        raise ValueError(f"Z = {z!r} is invalid: allowed range is 0 < Z < inf [m] (base amplitude)")
    return z


def _check_window(omega: Any) -> tuple[float, float]:
    return check_omega_window(omega)  # one message for every entry point, naming ``omega``


def _omega_far(w_max: float, o: ContinuationOptions) -> float | None:
    """``o.omega_far`` [rad/s] checked against the window, or None: the core's default, far
    beyond both the window and the large-amplitude backbone, max(50 w_max, 10 sqrt((kv + kh)/m))."""
    if o.omega_far is None:
        return None
    far = float(o.omega_far)
    if far <= w_max:
        raise ValueError(
            f"omega_far = {far!r} is invalid: "
            f"allowed range is omega_far > w_max = {w_max!r} [rad/s]"
        )
    return far


def _continue(
    iso: Isolator,
    Z: Any,
    omega: Any,
    options: ContinuationOptions | None,
    mhb: tuple[int, bool, int, bool] | None = None,
    ratchet: bool = False,
) -> Any:
    """The one entry to the Rust continuation: validated arguments, the options as the core
    takes them; ``mhb = (harmonics, full_harmonics, samples, hill)`` selects the multi-harmonic
    balance, None the closed-form single-harmonic one; ``ratchet`` (with ``mhb`` on the full set)
    the steady-ratchet balance under the isolator's static load (drift per cycle as an unknown)."""
    if not isinstance(iso, Isolator):
        raise TypeError(f"iso must be a qzsfric.Isolator, got {type(iso).__name__}")
    z = _check_z(Z)
    w_min, w_max = _check_window(omega)
    core_options = core_options_for(options, w_max)
    if mhb is None:
        return _core.hb_continue(iso, z, (w_min, w_max), core_options)
    h, full, samples, hill = mhb
    if ratchet:
        return _core.ratchet_continue(iso, z, (w_min, w_max), core_options, (h, samples), hill)
    return _core.mhb_continue(iso, z, (w_min, w_max), core_options, (h, full, samples), hill)


# The fields of the core's single-harmonic branch that continue_branch hands out as a dict.
_BRANCH_FIELDS = (
    "xs",
    "xc",
    "omega",
    "u",
    "domega_ds",
    "max_re",
    "floquet1_re",
    "floquet1_im",
    "floquet2_re",
    "floquet2_im",
    "kink",
    "iterations",
    "special",
    "status",
    "message",
    "omega_scale",
    "stats",
)


def continue_branch(
    iso: Isolator, Z: float, omega: tuple[float, float], options: ContinuationOptions | None = None
) -> dict[str, Any]:
    """Raw continuation result (dict of numpy arrays, special points, status); see ``qf.frf``.

    Raises ``qzsfric.SolverError`` when no solution is found at ``w_min``; other failures end the
    branch early with ``status`` and ``message`` set.
    """
    raw = _continue(iso, Z, omega, options)
    return {k: getattr(raw, k) for k in _BRANCH_FIELDS}


def residual(
    iso: Isolator, Z: float, Xs: float, Xc: float, omega: float, side: str = "auto"
) -> tuple[NDArray[np.float64], NDArray[np.float64], float]:
    """Harmonic-balance residual R [N] (2,), Jacobian dR/d(Xs, Xc, omega) (2, 3) and U [m].

    ``side`` selects the one-sided Jacobian at the slip kink ("auto", "stuck", "slip")."""
    r, j, u = _core.hb_residual(iso, _check_z(Z), float(Xs), float(Xc), float(omega), side)
    return np.asarray(r), np.asarray(j), float(u)


def correct(
    iso: Isolator,
    Z: float,
    y_pred: ArrayLike,
    tangent: ArrayLike,
    omega_scale: float,
    max_iter: int = 12,
) -> tuple[NDArray[np.float64], int, bool, NDArray[np.float64], float]:
    """One pseudo-arc-length corrector run in Rust, in scaled unknowns
    ``y = (Xs/Z, Xc/Z, omega/omega_scale)``: solves ``R(y) = 0``, ``t . (y - y_pred) = 0``.

    Returns (y, iterations, converged, physical Jacobian (2, 3) at y, scaled residual norm)."""
    yp = [float(v) for v in np.asarray(y_pred, dtype=float).ravel()]
    tt = [float(v) for v in np.asarray(tangent, dtype=float).ravel()]
    if len(yp) != 3 or len(tt) != 3:
        raise ValueError(
            "y_pred and tangent must have 3 components (Xs/Z, Xc/Z, omega/omega_scale)"
        )
    y, it, ok, jac, res = _core.hb_correct(
        iso, _check_z(Z), yp, tt, float(omega_scale), int(max_iter)
    )
    return np.asarray(y), int(it), bool(ok), np.asarray(jac), float(res)
