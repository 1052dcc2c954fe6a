"""Frequency response of the base-excited isolator by single-harmonic balance.

``qf.frf(iso, Z, omega=(w_min, w_max))`` follows the WHOLE branch through a genuine solution at
``w_min`` (the smallest root of the exact amplitude equation, polished by Newton: at exact QZS
there is no quasi-static low-frequency end) through every fold, including the
non-smooth folds at the slip kink U = d, until the branch has left the window for good: beyond
``w_max`` on a stable post-resonance point (relative motion lagging the base by more than 134
degrees), and below ``w_min`` once the branch has crossed ``w_min`` as often as there are
solutions there (if ``w_min`` lies in a multi-solution range, the branch is also traced backwards
from the start). Points outside the window are kept (a frictionless QZS upper branch can fold far
beyond it); ``FRF.in_window`` marks the others.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from ._errors import omega_scale_warning
from .continuation import ContinuationOptions, _check_window, _check_z, continue_branch
from .isolator import Isolator
from .stability import MARGINAL_TOL

__all__ = ["FRF", "FRFWarning", "SpecialPoint", "frf"]


class FRFWarning(UserWarning):
    """The continuation stopped before the branch left the window (see ``FRF.message``)."""


class SpecialPoint(NamedTuple):
    """A special point located on the branch.

    ``kind``: ``"fold_jump_down"`` (local maximum of omega along the branch: an upward sweep
    loses the branch there and jumps down, for the hardening QZS spring), ``"fold_jump_up"``
    (local minimum of omega), ``"slip_onset"`` / ``"slip_end"`` (U = d, entering / leaving
    stick-slip along the branch), ``"stability_loss"`` / ``"stability_gain"``, ``"peak_T_abs"`` /
    ``"peak_T_rel"`` (local maxima along the branch). ``smooth`` is False when the point sits on a
    slip kink (e.g. a non-smooth fold). ``index``: branch point at or just before it. ``refined``
    is False only when refinement was switched off or failed (then the point is the branch point
    just after the sign change). Stability changes are reported between asymptotically stable and
    unstable points; transitions from marginal (c = 0, stuck) points are not."""

    kind: str
    omega: float
    Omega: float
    T_abs: float
    T_rel: float
    Xs: float
    Xc: float
    U: float
    index: int
    smooth: bool
    refined: bool = True


def _f(a: Any) -> NDArray[np.float64]:
    return np.asarray(a, dtype=np.float64)


@dataclass(frozen=True, eq=False)
class FRF:
    """Frequency response along one continued branch (per-point arrays in branch order).

    Attributes
    ----------
    iso : Isolator
    Z : float
        Base amplitude [m].
    window : (float, float)
        The requested (w_min, w_max) [rad/s].
    omega, Omega : arrays
        Excitation frequency [rad/s] and omega / omega_n [-].
    Xs, Xc, U : arrays
        Sine/cosine coefficients of the absolute motion and relative amplitude [m].
    T_abs, T_rel : arrays
        First-harmonic transmissibilities |X1|/Z and U/Z [-].
    T_abs_pp, T_rel_pp : arrays
        Half peak-to-peak of x and u over Z; equal to T_abs, T_rel for one harmonic.
    stable, marginal : bool arrays
        Hill's method: stable iff both Floquet exponents have Re < tol; marginal iff
        |max Re| <= tol (tol = 1e-9 omega), which happens for fully stuck points with c = 0.
        Marginal points count as stable.
    stuck : bool array
        The element never slips over the period (U <= d).
    kink : bool array
        Points inserted exactly at U = d.
    floquet : complex array (n, 2)
        Floquet exponents [1/s], largest real part first.
    domega_ds : array
        omega-component of the unit tangent (scaled); its sign changes at folds.
    special : list of SpecialPoint
    status : str
        "complete", "point_cap", "omega_cap" or "step_underflow"; ``message`` says what to do.
    """

    iso: Isolator
    Z: float
    window: tuple[float, float]
    omega: NDArray[np.float64]
    Xs: NDArray[np.float64]
    Xc: NDArray[np.float64]
    U: NDArray[np.float64]
    stable: NDArray[np.bool_]
    marginal: NDArray[np.bool_]
    stuck: NDArray[np.bool_]
    kink: NDArray[np.bool_]
    floquet: NDArray[np.complex128]
    domega_ds: NDArray[np.float64]
    iterations: NDArray[np.int64]
    special: list[SpecialPoint]
    status: str
    message: str
    stats: dict[str, int] = field(default_factory=dict)

    # -- derived per-point fields ------------------------------------------------------------
    @property
    def Omega(self) -> NDArray[np.float64]:
        """omega / omega_n [-] (omega_n = sqrt(kv/m))."""
        return self.omega / self.iso.omega_n

    @property
    def X(self) -> NDArray[np.float64]:
        """Amplitude of the absolute motion [m]."""
        return np.hypot(self.Xs, self.Xc)

    @property
    def T_abs(self) -> NDArray[np.float64]:
        """Absolute transmissibility |X1| / Z [-] (eq 30)."""
        return self.X / self.Z

    @property
    def T_rel(self) -> NDArray[np.float64]:
        """Relative transmissibility U / Z [-] (eq 29)."""
        return self.U / self.Z

    @property
    def T_abs_pp(self) -> NDArray[np.float64]:
        """Half peak-to-peak of x over Z; equals T_abs for harmonics = 1."""
        return self.T_abs

    @property
    def T_rel_pp(self) -> NDArray[np.float64]:
        """Half peak-to-peak of u over Z; equals T_rel for harmonics = 1."""
        return self.T_rel

    @property
    def in_window(self) -> NDArray[np.bool_]:
        """Points with w_min <= omega <= w_max."""
        return (self.omega >= self.window[0]) & (self.omega <= self.window[1])

    # -- special points ----------------------------------------------------------------------
    def special_of(self, *kinds: str) -> list[SpecialPoint]:
        """Special points of the given kinds, in branch order."""
        return [s for s in self.special if s.kind in kinds]

    @property
    def folds(self) -> list[float]:
        """omega [rad/s] of every fold (saddle-node point, smooth or at a slip kink), in branch
        order."""
        return [s.omega for s in self.special_of("fold_jump_down", "fold_jump_up")]

    @property
    def jump_down(self) -> list[float]:
        """omega [rad/s] of the folds where an upward sweep loses the branch."""
        return [s.omega for s in self.special_of("fold_jump_down")]

    @property
    def jump_up(self) -> list[float]:
        """omega [rad/s] of the folds where a downward sweep loses the branch."""
        return [s.omega for s in self.special_of("fold_jump_up")]

    @property
    def slip_ranges(self) -> list[tuple[float, float]]:
        """(omega at slip onset, omega at slip end) [rad/s] of each stick-slip stretch of the
        branch, in branch order (a stretch slipping at an end of the branch is closed there)."""
        return [(a.omega, b.omega) for a, b in self._slip_stretches()]

    def _slip_stretches(self) -> list[tuple[SpecialPoint, SpecialPoint]]:
        """(onset, end) pairs; a stretch open at either end of the branch is closed by a
        pseudo point of kind "branch_end" at the first/last branch point."""
        n = len(self.omega)

        def end_point(k: int) -> SpecialPoint:
            return SpecialPoint(
                "branch_end",
                float(self.omega[k]),
                float(self.Omega[k]),
                float(self.T_abs[k]),
                float(self.T_rel[k]),
                float(self.Xs[k]),
                float(self.Xc[k]),
                float(self.U[k]),
                k,
                True,
            )

        out = []
        start = end_point(0) if n and not self.stuck[0] else None
        for s in self.special_of("slip_onset", "slip_end"):
            if s.kind == "slip_onset":
                start = s
            elif start is not None:
                out.append((start, s))
                start = None
        if start is not None:
            out.append((start, end_point(n - 1)))
        return out

    @property
    def slip_extents(self) -> list[tuple[float, float]]:
        """(lowest, highest) omega [rad/s] reached by each stick-slip stretch of the branch,
        counting the folds inside it (the branch may turn back while slipping)."""
        out = []
        for a, b in self._slip_stretches():
            ws = [a.omega, b.omega] + [
                f.omega
                for f in self.special_of("fold_jump_down", "fold_jump_up")
                if a.index <= f.index <= b.index
            ]
            out.append((min(ws), max(ws)))
        return out

    def peak(self, kind: str = "abs", in_window: bool = True) -> SpecialPoint | None:
        """The highest refined local maximum of T_abs (``kind="abs"``) or T_rel (``"rel"``),
        optionally only within the window; None when the branch has no interior maximum."""
        name = {"abs": "peak_T_abs", "rel": "peak_T_rel"}.get(kind)
        if name is None:
            raise ValueError(f'kind = {kind!r} is invalid: allowed values are "abs", "rel"')
        w0, w1 = self.window
        cand = [s for s in self.special_of(name) if not in_window or w0 <= s.omega <= w1]
        if not cand:
            return None
        return max(cand, key=lambda s: s.T_abs if kind == "abs" else s.T_rel)

    # -- output ------------------------------------------------------------------------------
    def to_dataframe(self) -> Any:
        """pandas DataFrame of the per-point fields, in branch order."""
        import pandas as pd

        return pd.DataFrame(
            {
                "omega": self.omega,
                "Omega": self.Omega,
                "Xs": self.Xs,
                "Xc": self.Xc,
                "U": self.U,
                "T_abs": self.T_abs,
                "T_rel": self.T_rel,
                "T_abs_pp": self.T_abs_pp,
                "T_rel_pp": self.T_rel_pp,
                "stable": self.stable,
                "marginal": self.marginal,
                "stuck": self.stuck,
                "kink": self.kink,
                "floquet1": self.floquet[:, 0],
                "floquet2": self.floquet[:, 1],
                "in_window": self.in_window,
            }
        )

    def plot(self, ax: Any = None, kind: str = "abs") -> Any:
        """Transmissibility vs Omega (matplotlib). Stable: solid; unstable: dashed red;
        stick-slip stretches shaded; folds marked. ``kind``: "abs" (T_abs) or "rel" (T_rel)."""
        if kind not in ("abs", "rel"):
            raise ValueError(f'kind = {kind!r} is invalid: allowed values are "abs", "rel"')
        from .plotting import _axes

        ax = _axes(ax)
        x = self.Omega
        y = self.T_abs if kind == "abs" else self.T_rel
        st = self.stable
        # split into runs of equal stability (sharing the boundary point)
        edges = np.flatnonzero(st[1:] != st[:-1]) + 1
        bounds = np.concatenate([[0], edges, [len(x)]])
        lab_s = lab_u = True
        for a, b in zip(bounds[:-1], bounds[1:], strict=True):
            sl = slice(max(a - 1, 0), b)
            if st[a]:
                ax.plot(x[sl], y[sl], "-", color="C0", lw=1.6, label="stable" if lab_s else None)
                lab_s = False
            else:
                ax.plot(x[sl], y[sl], "--", color="C3", lw=1.4, label="unstable" if lab_u else None)
                lab_u = False
        lab = True
        wn = self.iso.omega_n
        for w0, w1 in self.slip_ranges:
            ax.axvspan(
                min(w0, w1) / wn,
                max(w0, w1) / wn,
                color="C1",
                alpha=0.15,
                lw=0,
                label="stick-slip" if lab else None,
            )
            lab = False
        for s in self.special_of("fold_jump_down", "fold_jump_up"):
            ax.plot(s.Omega, s.T_abs if kind == "abs" else s.T_rel, "kx", ms=6)
        ax.set_xlim(self.window[0] / wn, self.window[1] / wn)
        inw = self.in_window
        if inw.any():  # the branch may reach far outside the window (e.g. a distant fold)
            ax.set_ylim(0.0, 1.05 * float(np.max(y[inw])))
        ax.set_xlabel(r"$\Omega = \omega/\omega_n$")
        ax.set_ylabel(
            "absolute transmissibility X/Z" if kind == "abs" else "relative transmissibility U/Z"
        )
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        return ax


def frf(
    iso: Isolator,
    Z: float,
    omega: tuple[float, float],
    harmonics: int = 1,
    *,
    options: ContinuationOptions | None = None,
    warn: bool = True,
    aft: bool = False,
    full_harmonics: bool = False,
    samples: int | None = None,
    stability: bool = True,
) -> FRF:
    """Frequency response by harmonic balance with pseudo-arc-length continuation.

    ``harmonics = 1`` (default) uses the closed-form single-harmonic balance; ``harmonics > 1``
    (or ``aft=True``) the multi-harmonic balance with the alternating frequency-time (AFT)
    scheme, returning an :class:`MHBFRF`.

    Parameters
    ----------
    iso : Isolator
    Z : float
        Base amplitude [m], ``0 < Z < inf``.
    omega : (float, float)
        Frequency window (w_min, w_max) [rad/s], ``0 < w_min < w_max < inf``. The branch starts
        at w_min and is followed until it has left the window for good.
    harmonics : int
        Highest harmonic order H (1 <= H <= 200); odd orders only unless ``full_harmonics``.
    options : ContinuationOptions, optional
        Step-size and stopping controls.
    warn : bool
        Emit an ``FRFWarning`` when the branch stopped early (status other than "complete").
    aft : bool
        Use the multi-harmonic AFT path even for ``harmonics = 1`` (for cross-checks).
    full_harmonics : bool
        Multi-harmonic only: balance all orders 0..H instead of the odd ones.
    samples : int, optional
        Multi-harmonic only: AFT time samples per period (default: chosen from H; the value
        used is the result's ``samples``).
    stability : bool
        Multi-harmonic only: Hill's method per point (on the full set 0..H).

    Returns
    -------
    FRF

    Examples
    --------
    >>> import qzsfric as qf
    >>> iso = qf.Isolator.paper()
    >>> r = qf.frf(iso, 0.055 * iso.a, omega=(0.02 * iso.omega_n, 0.6 * iso.omega_n))
    >>> [round(w / iso.omega_n, 3) for w in r.jump_down]
    [0.183]
    """
    if not isinstance(iso, Isolator):
        raise TypeError(f"iso must be a qzsfric.Isolator, got {type(iso).__name__}")
    z = _check_z(Z)
    window = _check_window(omega)
    if warn and (looks_normalised := omega_scale_warning(window[1], iso.omega_n)):
        warnings.warn(f"frf: {looks_normalised}", FRFWarning, stacklevel=2)
    if isinstance(harmonics, bool) or not isinstance(harmonics, (int, np.integer)) or harmonics < 1:
        raise ValueError(f"harmonics = {harmonics!r} is invalid: allowed values are integers >= 1")
    if harmonics != 1 or aft:
        from .mhb import frf_mhb

        return frf_mhb(
            iso,
            z,
            window,
            int(harmonics),
            options=options,
            full_harmonics=full_harmonics,
            samples=samples,
            stability=stability,
            warn=warn,
        )
    if warn and iso.is_bistable and not iso.has_friction:  # with friction: ValueError below
        warnings.warn(
            f"frf: bistable geometry (k0 = {iso.k0:g} N/m < 0): single-harmonic balance without a "
            "constant term only follows motions symmetric about the unstable centre (cross-well); "
            "small intrawell oscillations about either stable equilibrium are not represented "
            "(they need a constant term in the balance)",
            FRFWarning,
            stacklevel=2,
        )
    raw = continue_branch(iso, z, window, options)
    w = _f(raw["omega"])
    max_re = _f(raw["max_re"])
    tol = MARGINAL_TOL * w
    d = iso.slip_deflection if iso.has_friction else math.inf
    u = _f(raw["u"])
    kink = np.asarray(raw["kink"], dtype=bool)
    wn = iso.omega_n
    special = []
    for kind, xs, xc, om, uu, idx, smooth, refined in raw["special"]:
        special.append(
            SpecialPoint(
                kind,
                om,
                om / wn,
                math.hypot(xs, xc) / z,
                uu / z,
                xs,
                xc,
                uu,
                int(idx),
                bool(smooth),
                bool(refined),
            )
        )
    fl = np.stack(
        [
            _f(raw["floquet1_re"]) + 1j * _f(raw["floquet1_im"]),
            _f(raw["floquet2_re"]) + 1j * _f(raw["floquet2_im"]),
        ],
        axis=1,
    )
    res = FRF(
        iso=iso,
        Z=z,
        window=window,
        omega=w,
        Xs=_f(raw["xs"]),
        Xc=_f(raw["xc"]),
        U=u,
        stable=max_re < tol,
        marginal=np.abs(max_re) <= tol,
        stuck=(u <= d) | kink,
        kink=kink,
        floquet=fl,
        domega_ds=_f(raw["domega_ds"]),
        iterations=np.asarray(raw["iterations"], dtype=np.int64),
        special=special,
        status=str(raw["status"]),
        message=str(raw["message"]),
        stats=dict(raw["stats"]),
    )
    if warn and res.status != "complete":
        warnings.warn(f"frf: {res.status}: {res.message}", FRFWarning, stacklevel=2)
    return res
