"""Multi-harmonic balance with the alternating frequency-time (AFT) scheme.

``qf.frf(iso, Z, omega=(w_min, w_max), harmonics=H)`` with ``H > 1`` (or ``aft=True``) lands here.
Unknowns are the Fourier coefficients of the absolute motion
``x(theta) = [c0] + sum_k a_k sin(k theta) + b_k cos(k theta)``, ``theta = omega t``, over the odd
orders ``1, 3, ..., <= H`` (default: the symmetric isolator has no even harmonics) or the full set
``0..H`` (``full_harmonics=True``). ``H`` is the HIGHEST harmonic order, as in NLvib and pyHarm.

The element force is computed in the time domain by marching the QZS-spring Jenkins element over
one period, visiting the turning points of ``u`` between samples so that the force samples are
exact; the Jacobian is the exact derivative of that march (see ``rust/src/mhb/aft.rs``). The
number of samples per period defaults to ``N = max(256, 2^ceil(log2(32 H)))``
(:func:`default_samples`); every branch point carries ``aft_error``, the residual re-evaluated
with 2N samples over ``kv Z``, so a user can see that the result is converged in N.

Stability: Hill's method on the full harmonic set (size ``2(2H+1)`` after linearisation), the two
eigenvalues of smallest ``|Im|`` as Floquet exponents, and ``hill_accuracy`` (how far the siblings
``lambda +- i omega`` are from the computed spectrum, over omega).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _core
from .continuation import ContinuationOptions, _check_window, _check_z
from .frf import FRF, FRFWarning, SpecialPoint
from .isolator import Isolator

__all__ = [
    "MHBFRF",
    "HarmonicConvergence",
    "default_samples",
    "frf_mhb",
    "harmonic_convergence",
    "harmonic_orders",
    "hill",
    "mhb_residual",
    "element_march",
]

#: |Re lambda| / omega at or below which a point is reported marginal.
MARGINAL_TOL = 1e-9


def _check_harmonics(h: Any) -> int:
    if isinstance(h, bool) or not isinstance(h, (int, np.integer)) or not 1 <= h <= 200:
        raise ValueError(
            f"harmonics = {h!r} is invalid: allowed values are integers 1 <= harmonics <= 200 "
            "(highest harmonic order)"
        )
    return int(h)


def _check_samples(samples: Any, h: int) -> int:
    if samples is None:
        return int(_core.mhb_default_samples(h))
    lo = max(8, 2 * h + 2)
    if (
        isinstance(samples, bool)
        or not isinstance(samples, (int, np.integer))
        or not lo <= samples <= 65536
    ):
        raise ValueError(
            f"samples = {samples!r} is invalid: allowed values are integers "
            f"{lo} <= samples <= 65536 (time samples per period, at least 2 H + 2)"
        )
    return int(samples)


def default_samples(harmonics: int) -> int:
    """The documented rule ``N = max(256, 2^ceil(log2(32 H)))`` of time samples per period."""
    return int(_core.mhb_default_samples(_check_harmonics(harmonics)))


def harmonic_orders(harmonics: int, full: bool = False) -> tuple[list[int], bool]:
    """(orders k >= 1, mean included?) of the balanced set: odd orders up to H, or 0..H."""
    h = _check_harmonics(harmonics)
    return (list(range(1, h + 1)) if full else list(range(1, h + 1, 2))), bool(full)


def _first(orders_mean: tuple[list[int], bool]) -> int:
    """Column of a_1 in the coefficient vector."""
    return 1 if orders_mean[1] else 0


def mhb_residual(
    iso: Isolator,
    Z: float,
    q: ArrayLike,
    omega: float,
    harmonics: int,
    *,
    full_harmonics: bool = False,
    samples: int | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64], bool]:
    """AFT residual R [N] (n,), exact Jacobian dR/d(q, omega) (n, n+1) and the stuck flag.

    ``q``: coefficients of the absolute motion [m], layout ``[c0,] a_1, b_1, a_3, b_3, ...`` (see
    :func:`harmonic_orders`); ``omega`` [rad/s]."""
    h = _check_harmonics(harmonics)
    qq = np.ascontiguousarray(q, dtype=np.float64).ravel()
    n = _check_samples(samples, h)
    r, j, stuck = _core.mhb_residual(
        iso._params, _check_z(Z), qq, float(omega), h, bool(full_harmonics), n
    )
    return np.asarray(r), np.asarray(j), bool(stuck)


def element_march(
    iso: Isolator,
    Z: float,
    q: ArrayLike,
    harmonics: int,
    *,
    full_harmonics: bool = False,
    samples: int | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """(theta_j, F_j [N], dF_j/dq [N/m]) of the element force over one period of the steady loop
    for the motion with coefficients ``q`` [m]."""
    h = _check_harmonics(harmonics)
    n = _check_samples(samples, h)
    qq = np.ascontiguousarray(q, dtype=np.float64).ravel()
    f, dfdq = _core.mhb_march(iso._params, _check_z(Z), qq, h, bool(full_harmonics), n)
    return 2 * np.pi * np.arange(n) / n, np.asarray(f), np.asarray(dfdq)


def hill(
    iso: Isolator,
    omega: float,
    jacobian: ArrayLike,
    harmonics: int,
    *,
    full_harmonics: bool = True,
) -> tuple[NDArray[np.complex128], float, NDArray[np.complex128]]:
    """Hill's method for H harmonics: (two Floquet exponents [1/s], largest Re first; accuracy
    indicator [-]; whole spectrum [1/s]) from ``jacobian`` = dR/dq [N/m] on the layout."""
    w = float(omega)
    if not (math.isfinite(w) and w > 0):
        raise ValueError(f"omega = {omega!r} is invalid: allowed range is 0 < omega < inf [rad/s]")
    a = np.ascontiguousarray(jacobian, dtype=np.float64)
    if a.ndim != 2 or not np.isfinite(a).all():
        raise ValueError(f"jacobian must be a finite 2-d array, got shape {a.shape}")
    ex, acc, spec = _core.mhb_hill(
        a, iso.m, iso.c, w, _check_harmonics(harmonics), bool(full_harmonics)
    )
    return (
        np.array([complex(*z) for z in ex]),
        float(acc),
        np.array([complex(*z) for z in spec]),
    )


@dataclass(frozen=True, eq=False)
class MHBFRF(FRF):
    """Frequency response by multi-harmonic balance (an :class:`FRF` with more fields).

    The attributes below come in addition to those of :class:`FRF`.

    Attributes
    ----------
    harmonics : int
        Highest harmonic order H.
    full_harmonics : bool
        All orders 0..H (True) or odd orders only (False).
    orders : list of int
        Balanced orders k >= 1 (the mean is included iff ``full_harmonics``).
    samples : int
        Time samples per period of the AFT.
    coefficients : array (n_points, n)
        Coefficients of the absolute motion [m], layout ``[c0,] a_1, b_1, a_k, b_k, ...``.
    x_pp, u_pp : arrays
        Half peak-to-peak of x and of u = x - z [m] (from the time signal of all harmonics).
    aft_error : array
        Residual re-evaluated with 2N samples at each solution, over kv Z [-]: the AFT sampling
        error; converged in N when it is small against the accuracy you need.
    hill_accuracy : array
        Hill accuracy indicator per point [-] (sibling consistency of the two exponents: how far
        lambda +- i omega are from the computed spectrum, over omega; ~1e-12 when converged).
    hill_accuracy_dominant : array
        The same for the exponent with the largest real part, the one that decides stability
        (in stick-slip the second exponent is a poorly resolved fast decay: its indicator is
        large while the dominant one stays small).
    """

    harmonics: int = 1
    full_harmonics: bool = False
    orders: list[int] = field(default_factory=list)
    samples: int = 0
    coefficients: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 0)))
    x_pp: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    u_pp: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    aft_error: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    hill_accuracy: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    hill_accuracy_dominant: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))

    @property
    def T_abs_pp(self) -> NDArray[np.float64]:
        """Half peak-to-peak of the absolute motion x over Z [-]."""
        return self.x_pp / self.Z

    @property
    def T_rel_pp(self) -> NDArray[np.float64]:
        """Half peak-to-peak of the relative motion u over Z [-]."""
        return self.u_pp / self.Z

    def harmonic_amplitudes(self) -> NDArray[np.float64]:
        """|X_k| [m] per point (n_points, len(orders)): amplitude of each balanced order."""
        off = 1 if self.full_harmonics else 0
        c = self.coefficients
        return np.hypot(c[:, off::2], c[:, off + 1 :: 2])

    def time_signal(self, index: int, n: int = 512) -> tuple[NDArray[np.float64], ...]:
        """(theta [rad], x [m], u [m]) over one period at branch point ``index``."""
        th = 2 * np.pi * np.arange(n) / n
        c = self.coefficients[index]
        x = np.full(n, c[0] if self.full_harmonics else 0.0)
        off = 1 if self.full_harmonics else 0
        for i, k in enumerate(self.orders):
            x += c[off + 2 * i] * np.sin(k * th) + c[off + 2 * i + 1] * np.cos(k * th)
        return th, x, x - self.Z * np.sin(th)

    def to_dataframe(self) -> Any:
        """pandas DataFrame of the per-point fields, with the multi-harmonic extras."""
        df = super().to_dataframe()
        df["aft_error"] = self.aft_error
        df["hill_accuracy"] = self.hill_accuracy
        df["hill_accuracy_dominant"] = self.hill_accuracy_dominant
        return df


def frf_mhb(
    iso: Isolator,
    Z: float,
    omega: tuple[float, float],
    harmonics: int,
    *,
    options: ContinuationOptions | None = None,
    full_harmonics: bool = False,
    samples: int | None = None,
    stability: bool = True,
    warn: bool = True,
) -> MHBFRF:
    """Frequency response by multi-harmonic balance (AFT) with pseudo-arc-length continuation.

    Parameters
    ----------
    iso : Isolator
    Z : float
        Base amplitude [m].
    omega : (float, float)
        Window (w_min, w_max) [rad/s]; the branch starts at w_min from the single-harmonic solution
        of smallest amplitude, polished with H harmonics, and is followed through every fold until
        it leaves the window for good (beyond w_max on the stable post-resonance branch, or below
        w_min with omega decreasing).
    harmonics : int
        Highest harmonic order H, 1 <= H <= 200.
    options : ContinuationOptions, optional
    full_harmonics : bool
        Balance all orders 0..H instead of the odd ones.
    samples : int, optional
        AFT samples per period (default :func:`default_samples`).
    stability : bool
        Hill's method per point (on the full set 0..H).
    warn : bool
        Warn (``FRFWarning``) when the branch stopped early.

    Notes
    -----
    Ctrl-C raises ``KeyboardInterrupt`` (no partial branch): the loop checks for signals every
    0.2 s of wall time between Newton iterations and points, so it stops within about 0.2 s plus
    one point (~10 ms at H = 40; one Hill eigenproblem, ~2 s at H = 200 with the full set, cannot
    be cut short).
    """
    if not isinstance(iso, Isolator):
        raise TypeError(f"iso must be a qzsfric.Isolator, got {type(iso).__name__}")
    z = _check_z(Z)
    w_min, w_max = _check_window(omega)
    h = _check_harmonics(harmonics)
    n = _check_samples(samples, h)
    o = options or ContinuationOptions()
    far_default = max(50.0 * w_max, 10.0 * math.sqrt((iso.kv + iso.kh) / iso.m))
    far = far_default if o.omega_far is None else float(o.omega_far)
    if far <= w_max:
        raise ValueError(
            f"omega_far = {far!r} is invalid: "
            f"allowed range is omega_far > w_max = {w_max!r} [rad/s]"
        )
    raw = _core.mhb_continue(
        iso._params,
        z,
        w_min,
        w_max,
        o.ds_initial,
        o.ds_min,
        o.ds_max,
        o.max_angle,
        int(o.max_points),
        int(o.max_iter),
        int(o.target_iter),
        far,
        bool(o.refine),
        h,
        bool(full_harmonics),
        n,
        bool(stability),
    )
    lay = harmonic_orders(h, full_harmonics)
    i1 = _first(lay)
    q = np.asarray(raw["q"], dtype=np.float64)
    w = np.asarray(raw["omega"], dtype=np.float64)
    xs, xc = q[:, i1], q[:, i1 + 1]
    u1 = np.hypot(xs - z, xc)
    wn = iso.omega_n
    special = []
    for kind, qs, om, idx, refined in raw["special"]:
        a, b = qs[i1], qs[i1 + 1]
        special.append(
            SpecialPoint(
                kind,
                om,
                om / wn,
                math.hypot(a, b) / z,
                math.hypot(a - z, b) / z,
                a,
                b,
                math.hypot(a - z, b),
                int(idx),
                kind not in ("slip_onset", "slip_end"),
                bool(refined),
            )
        )
    max_re = np.asarray(raw["max_re"], dtype=np.float64)
    tol = MARGINAL_TOL * w
    if stability:
        stable = max_re < tol
        marginal = np.abs(max_re) <= tol
    else:
        stable = np.ones(len(w), dtype=bool)
        marginal = np.zeros(len(w), dtype=bool)
    fl = np.stack(
        [
            np.asarray(raw["floquet1_re"]) + 1j * np.asarray(raw["floquet1_im"]),
            np.asarray(raw["floquet2_re"]) + 1j * np.asarray(raw["floquet2_im"]),
        ],
        axis=1,
    )
    res = MHBFRF(
        iso=iso,
        Z=z,
        window=(w_min, w_max),
        omega=w,
        Xs=xs,
        Xc=xc,
        U=u1,
        stable=stable,
        marginal=marginal,
        stuck=np.asarray(raw["stuck"], dtype=bool),
        kink=np.zeros(len(w), dtype=bool),
        floquet=fl,
        domega_ds=np.asarray(raw["domega_ds"], dtype=np.float64),
        iterations=np.asarray(raw["iterations"], dtype=np.int64),
        special=special,
        status=str(raw["status"]),
        message=str(raw["message"]),
        stats=dict(raw["stats"]),
        harmonics=h,
        full_harmonics=bool(full_harmonics),
        orders=lay[0],
        samples=int(raw["samples"]),
        coefficients=q,
        x_pp=np.asarray(raw["x_pp"], dtype=np.float64),
        u_pp=np.asarray(raw["u_pp"], dtype=np.float64),
        aft_error=np.asarray(raw["aft_error"], dtype=np.float64),
        hill_accuracy=np.asarray(raw["hill_accuracy"], dtype=np.float64),
        hill_accuracy_dominant=np.asarray(raw["hill_accuracy_dominant"], dtype=np.float64),
    )
    if warn and res.status != "complete":
        warnings.warn(f"frf: {res.status}: {res.message}", FRFWarning, stacklevel=3)
    return res


@dataclass(frozen=True)
class HarmonicConvergence:
    """Peak and fold frequencies of the FRF as the number of harmonics grows.

    Each attribute holds one entry per H in ``harmonics``.

    Attributes
    ----------
    harmonics : list of int
    peak_omega, peak_T_abs : arrays
        Highest refined peak of T_abs inside the window [rad/s], [-] (NaN if none).
    jump_down, jump_up : list of list of float
        Fold frequencies [rad/s] of each kind, in branch order.
    frfs : list of FRF
    """

    harmonics: list[int]
    peak_omega: NDArray[np.float64]
    peak_T_abs: NDArray[np.float64]
    jump_down: list[list[float]]
    jump_up: list[list[float]]
    frfs: list[FRF]

    def relative_change(self) -> NDArray[np.float64]:
        """|peak_omega(H) / peak_omega(H_last) - 1| and the same for the first jump-down fold,
        per H (max of the two): how far each H is from the most harmonic result."""
        ref_p = self.peak_omega[-1]
        ref_f = self.jump_down[-1][0] if self.jump_down[-1] else math.nan
        out = []
        for p, jd in zip(self.peak_omega, self.jump_down, strict=True):
            a = abs(p / ref_p - 1) if math.isfinite(ref_p) else 0.0
            b = abs(jd[0] / ref_f - 1) if jd and math.isfinite(ref_f) else 0.0
            out.append(max(a, b))
        return np.asarray(out)

    def to_dataframe(self) -> Any:
        import pandas as pd

        return pd.DataFrame(
            {
                "harmonics": self.harmonics,
                "peak_omega": self.peak_omega,
                "peak_T_abs": self.peak_T_abs,
                "jump_down": [jd[0] if jd else math.nan for jd in self.jump_down],
                "jump_up": [ju[0] if ju else math.nan for ju in self.jump_up],
                "relative_change": self.relative_change(),
            }
        )


def harmonic_convergence(
    iso: Isolator,
    Z: float,
    omega: tuple[float, float],
    harmonics: ArrayLike = (1, 3, 5, 7, 9),
    **kwargs: Any,
) -> HarmonicConvergence:
    """Peak and fold frequencies of ``qf.frf`` as H grows, so you see when one harmonic suffices.

    ``harmonics``: increasing highest orders; H = 1 uses the closed-form single-harmonic balance,
    H > 1 the AFT multi-harmonic balance. ``kwargs`` go to ``qf.frf``.

    Examples
    --------
    >>> import qzsfric as qf
    >>> iso = qf.Isolator.paper()
    >>> hc = qf.harmonic_convergence(iso, 0.055 * iso.a, (0.02 * iso.omega_n, 0.6 * iso.omega_n),
    ...                              harmonics=[1, 3])
    >>> len(hc.peak_omega)
    2
    """
    from .frf import frf

    hs = [_check_harmonics(int(h)) for h in np.atleast_1d(np.asarray(harmonics))]
    if not hs or any(b <= a for a, b in zip(hs, hs[1:], strict=False)):
        raise ValueError(f"harmonics = {harmonics!r} is invalid: need increasing integers >= 1")
    frfs = [frf(iso, Z, omega, harmonics=h, **kwargs) for h in hs]
    pk = [r.peak("abs") for r in frfs]
    return HarmonicConvergence(
        harmonics=hs,
        peak_omega=np.array([p.omega if p else math.nan for p in pk]),
        peak_T_abs=np.array([p.T_abs if p else math.nan for p in pk]),
        jump_down=[r.jump_down for r in frfs],
        jump_up=[r.jump_up for r in frfs],
        frfs=frfs,
    )
