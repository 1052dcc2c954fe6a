"""Frequency response of the base-excited isolator by harmonic balance: the FRF result module.

One result type for both balances (:class:`FRF`, and :class:`MHBFRF` with the multi-harmonic
extras), one assembly of special points and stability from the continuation core, the ``frf``
entry point (single-harmonic closed form or multi-harmonic AFT) and ``harmonic_convergence``.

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
from types import SimpleNamespace
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._errors import omega_scale_warning
from .continuation import ContinuationOptions, _check_window, _check_z, _continue
from .isolator import Isolator
from .mhb import _check_harmonics, _check_samples, _first, harmonic_orders
from .stability import MARGINAL_TOL

__all__ = [
    "FRF",
    "FRFWarning",
    "MHBFRF",
    "STYLE",
    "HarmonicConvergence",
    "SpecialPoint",
    "frf",
    "frf_mhb",
    "harmonic_convergence",
]

#: The one plot style of a frequency response (``FRF.plot``; matplotlib keyword arguments):
#: stable branch solid, unstable dashed, stick-slip stretches shaded, folds marked.
STYLE: dict[str, dict[str, Any]] = {
    "stable": {"ls": "-", "color": "C0", "lw": 1.6},
    "unstable": {"ls": "--", "color": "C3", "lw": 1.4},
    "stick_slip": {"color": "C1", "alpha": 0.15, "lw": 0},
    "fold": {"ls": "none", "marker": "x", "color": "k", "ms": 6},
}


class FRFWarning(UserWarning):
    """The continuation stopped before the branch left the window (see ``FRF.message``)."""


class SpecialPoint(NamedTuple):
    """A special point located on the branch.

    ``kind``: ``"fold_jump_down"`` (local maximum of omega along the branch: an upward sweep
    loses the branch there and jumps down, for the hardening QZS spring), ``"fold_jump_up"``
    (local minimum of omega), ``"slip_onset"`` / ``"slip_end"`` (U = d, entering / leaving
    stick-slip along the branch), ``"stability_loss"`` / ``"stability_gain"``, ``"peak_T_abs"`` /
    ``"peak_T_rel"`` (local maxima along the branch), ``"corner"`` (multi-harmonic branches: a
    corner that no slip test locates, e.g. where a ratcheting contact begins to slip a second
    time per cycle; located by bisection on ``slip_phases`` between the last point before it and
    the first after, to 1e-12 of the scaled unknowns, and inserted as a branch point; where the
    slip phases do not change across it, the branch point just before it, within the smallest
    continuation step, not refined). ``smooth`` is False when the point sits on a slip kink (e.g.
    a non-smooth fold) or a corner. ``index``: branch point at or just before it. ``refined`` is
    False when refinement was switched off or failed (then the point is the branch point just
    after the sign change) and for a corner not located. Stability changes are reported between
    asymptotically stable and unstable points; transitions from marginal (c = 0, stuck) points
    are not."""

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
    slip_phases : int array
        Slip phases per period of the steady motion (0 where stuck). One harmonic: 2 where the
        element slips (once each way). Several harmonics: counted in the time-domain march of
        the balance; it changes where a new slip phase appears (a turning point of the stretch
        in stick reaches a threshold) or one vanishes, at a corner of the branch. The steady
        ratchet slips one way once per cycle where the payload only sinks.
    kink : bool array
        Corners inserted exactly at the slip onset/end: where U = d (one harmonic), where the
        half range of u equals d (several harmonics), or where the slider level reaches an end
        of its stuck interval (the steady ratchet, ``full_harmonics=True`` with friction). Such
        a point is stuck (the element reaches the threshold without slipping) and carries the
        Floquet exponents of the side the branch arrives from; ``domega_ds`` is that of the side
        it leaves into.
    floquet : complex array (n, 2)
        Floquet exponents [1/s], largest real part first (Hill's method; on the slipping points
        of the multi-harmonic branch with ``full_harmonics=True`` and friction, ``ln(mu) / T`` of
        the exact multipliers, see :meth:`MHBFRF.floquet_multipliers`: the second, from the
        multiplier 0 of a slip phase, is a large negative number).
    domega_ds : array
        omega-component of the unit tangent (scaled); its sign changes at folds.
    special : list of SpecialPoint
    status : str
        "complete", "point_cap", "omega_cap" or "step_underflow"; ``message`` says what to do.
    ratchets : bool array
        Single-harmonic branch of an isolator with a static load: the stretch reaches the
        nearer slip threshold there (the contact slips one way, the payload ratchets; the
        single-harmonic balance does not follow the drift). All False without a static load.
        ``ratchet_ranges`` lists the (omega_lo, omega_hi) [rad/s] of the runs of such points.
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
    ratchets: NDArray[np.bool_] = field(default_factory=lambda: np.zeros(0, dtype=bool))
    slip_phases: NDArray[np.int64] = field(default_factory=lambda: np.zeros(0, dtype=np.int64))

    @property
    def ratchet_ranges(self) -> list[tuple[float, float]]:
        """(omega_lo, omega_hi) [rad/s] of each run of consecutive points that ratchet."""
        r = np.asarray(self.ratchets, dtype=bool)
        out: list[tuple[float, float]] = []
        i = 0
        while i < r.size:
            if r[i]:
                j = i
                while j + 1 < r.size and r[j + 1]:
                    j += 1
                seg = self.omega[i : j + 1]
                out.append((float(seg.min()), float(seg.max())))
                i = j + 1
            else:
                i += 1
        return out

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

    # -- design metrics ----------------------------------------------------------------------
    def metrics(self, gradients: bool = False) -> dict[str, float]:
        """The design metrics of this branch (definitions and units: ``qf.design_map``),
        computed by the same core code as each entry of a design map.

        ``gradients=True`` adds ``d_<metric>_d_<p>`` for p in m, kv, kh, a, L0, slip_force,
        zeta, Z (SI units; NaN where the metric has no defining condition). Single-harmonic
        branches only.

        A multi-harmonic FRF (odd orders, ``full_harmonics=False``) has the metrics of
        ``qf.design_map(..., harmonics=H)``: read from the first harmonic (``T_abs``,
        ``T_rel``, ``U``), ``energy_at_peak`` NaN, no gradients (see ``design_map``).
        """
        from . import _core

        mh = self if isinstance(self, MHBFRF) else None
        if mh is not None and mh.full_harmonics:
            raise ValueError(
                "metrics() is invalid for full_harmonics = True: allowed are single-harmonic "
                "FRFs and multi-harmonic ones on the odd orders (full_harmonics = False)"
            )
        if mh is not None and gradients:
            raise ValueError(
                f"gradients = True is invalid for a multi-harmonic FRF (harmonics = "
                f"{mh.harmonics}): allowed for harmonics = 1 only"
            )

        special = [
            (s.kind, s.Xs, s.Xc, s.omega, s.U, s.index, s.smooth, s.refined) for s in self.special
        ]
        branch = SimpleNamespace(
            iso=self.iso,
            Z=self.Z,
            window=self.window,
            omega=np.ascontiguousarray(self.omega),
            Xs=np.ascontiguousarray(self.Xs),
            Xc=np.ascontiguousarray(self.Xc),
            U=np.ascontiguousarray(self.U),
            stable=np.ascontiguousarray(self.stable),
            stuck=np.ascontiguousarray(self.stuck),
            special=special,
            harmonics=1 if mh is None else mh.harmonics,
            samples=0 if mh is None else mh.samples,
            coefficients=None if mh is None else np.ascontiguousarray(mh.coefficients),
        )
        vals, grads = _core.branch_metrics(branch, bool(gradients))
        names = list(_core.DESIGN_METRICS)
        out = {n: float(v) for n, v in zip(names, vals, strict=True)}
        if gradients:
            g = np.asarray(grads)
            for i, n in enumerate(names[:-1]):  # "slips" is a flag
                for j, p in enumerate(_core.DESIGN_PARAMS):
                    out[f"d_{n}_d_{p}"] = float(g[i, j])
        return out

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
                "slip_phases": self.slip_phases,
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
        labels = {"stable": "stable", "unstable": "unstable"}
        for a, b in zip(bounds[:-1], bounds[1:], strict=True):
            sl = slice(max(a - 1, 0), b)
            key = "stable" if st[a] else "unstable"
            ax.plot(x[sl], y[sl], label=labels.pop(key, None), **STYLE[key])
        lab = "stick-slip"
        wn = self.iso.omega_n
        for w0, w1 in self.slip_ranges:
            ax.axvspan(min(w0, w1) / wn, max(w0, w1) / wn, label=lab, **STYLE["stick_slip"])
            lab = None
        for s in self.special_of("fold_jump_down", "fold_jump_up"):
            ax.plot(s.Omega, s.T_abs if kind == "abs" else s.T_rel, **STYLE["fold"])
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
        Balance all orders 0..H with the mean (multi-harmonic, also for ``harmonics = 1``):
        with friction, the steady ratchet under the static load, with ``drift_per_cycle``.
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
    load = float(getattr(iso, "static_load", 0.0))
    if load > 0 and not load < iso.slip_force:
        raise ValueError(
            f"static_load = {load!r} is invalid: allowed range is 0 <= static_load < slip_force = "
            f"{iso.slip_force!r} [N] (the contact cannot hold the load at rest)"
        )
    if harmonics != 1 or aft or full_harmonics:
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
    raw = _continue(iso, z, window, options)
    w = _f(raw.omega)
    d = iso.slip_deflection if iso.has_friction else math.inf
    u = _f(raw.u)
    kink = np.asarray(raw.kink, dtype=bool)
    special = [
        _special(iso, z, kind, xs, xc, om, idx, smooth, refined, uu)
        for kind, xs, xc, om, uu, idx, smooth, refined in raw.special
    ]
    stable, marginal = _stability(_f(raw.max_re), w, True)
    ratchets = _single_harmonic_ratchets(iso, u)
    res = FRF(
        iso=iso,
        Z=z,
        window=window,
        omega=w,
        Xs=_f(raw.xs),
        Xc=_f(raw.xc),
        U=u,
        stable=stable,
        marginal=marginal,
        stuck=(u <= d) | kink,
        kink=kink,
        floquet=_floquet(raw.floquet1_re, raw.floquet1_im, raw.floquet2_re, raw.floquet2_im),
        domega_ds=_f(raw.domega_ds),
        iterations=np.asarray(raw.iterations, dtype=np.int64),
        special=special,
        status=str(raw.status),
        message=str(raw.message),
        stats=dict(raw.stats),
        ratchets=ratchets,
        slip_phases=np.where((u <= d) | kink, 0, 2).astype(np.int64),
    )
    if warn and ratchets.any():
        spans = ", ".join(f"{lo:.4g}-{hi:.4g}" for lo, hi in res.ratchet_ranges)
        warnings.warn(
            f"frf: the stretch reaches the slip threshold of the static load (the payload "
            f"ratchets) for omega in {spans} rad/s; the single-harmonic balance ignores the "
            f"drift there: use harmonics=H, full_harmonics=True for the drift per cycle",
            FRFWarning,
            stacklevel=2,
        )
    if warn and res.status != "complete":
        warnings.warn(f"frf: {res.status}: {res.message}", FRFWarning, stacklevel=2)
    return res


def _single_harmonic_ratchets(iso: Isolator, u: NDArray[np.float64]) -> NDArray[np.bool_]:
    """Points of a single-harmonic branch whose stretch s = s_rest + U sin leaves the stuck band
    [s_dn, s_up] of the static load (all False without one)."""
    if not iso.has_friction or float(getattr(iso, "static_load", 0.0)) == 0.0:
        return np.zeros(u.size, dtype=bool)
    s_dn, s_up = iso.slip_thresholds
    s0 = float(getattr(iso, "rest_point", 0.0))
    return np.asarray((s0 + u > s_up) | (s0 - u < s_dn), dtype=bool)


def _special(
    iso: Isolator,
    z: float,
    kind: str,
    xs: float,
    xc: float,
    om: float,
    idx: int,
    smooth: bool,
    refined: bool,
    u: float | None = None,
) -> SpecialPoint:
    """A special point from the first-harmonic coefficients (Xs, Xc) [m] at omega [rad/s] (and
    the relative amplitude U [m] when the core gives it)."""
    if u is None:
        u = math.hypot(xs - z, xc)
    return SpecialPoint(
        kind,
        om,
        om / iso.omega_n,
        math.hypot(xs, xc) / z,
        u / z,
        xs,
        xc,
        u,
        int(idx),
        bool(smooth),
        bool(refined),
    )


def _stability(
    max_re: NDArray[np.float64], w: NDArray[np.float64], enabled: bool
) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
    """(stable, marginal) per point from max Re of the Floquet exponents (tol 1e-9 omega);
    all stable and none marginal when Hill was not run."""
    if not enabled:
        return np.ones(len(w), dtype=bool), np.zeros(len(w), dtype=bool)
    tol = MARGINAL_TOL * w
    return max_re < tol, np.abs(max_re) <= tol


def _floquet(re1: Any, im1: Any, re2: Any, im2: Any) -> NDArray[np.complex128]:
    """The two Floquet exponents [1/s] per point, (n_points, 2), from their parts."""
    return np.stack(
        [_f(re1) + 1j * _f(im1), _f(re2) + 1j * _f(im2)],
        axis=1,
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
        NaN where Hill is not used: the slipping points of the ``full_harmonics=True`` branch
        with friction, whose exponents come from :meth:`floquet_multipliers`.
    hill_accuracy_dominant : array
        The same for the exponent with the largest real part, the one that decides stability
        (in stick-slip the second exponent is a poorly resolved fast decay: its indicator is
        large while the dominant one stays small).
    drift_per_cycle : array
        ``full_harmonics=True`` with friction (the steady-ratchet balance): the payload's drift
        per excitation cycle [m], equal to the slider's net slip per cycle; 0 where stuck,
        negative = sinking. Zeros on the odd-harmonic branch (no drift by symmetry). The
        coefficients are those of the periodic part of x (mean 0: the position drifts).
    level : array
        The steady-ratchet balance: the slider level unknown [m] (the slider's position where
        the element is stuck, relative to the periodic part of u); zeros elsewhere.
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
    drift_per_cycle: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    level: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))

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

    def floquet_multipliers(
        self, index: int | ArrayLike | None = None, steps: int = 4096
    ) -> NDArray[np.complex128]:
        """Floquet multipliers [-] of the balance's own periodic motion, from the variational
        equation of the element's stick and slip phases along it: (n_points, 2), or (2,) for
        one integer ``index``; largest modulus first. A check of the Hill verdict
        (``stable``) at stick-slip points.

        Along the motion of the point, a perturbation of the stretch ``ds`` and of the
        velocity obeys the stuck oscillator (stiffness ``g'(s)``) in stick; in slip the spring
        force stays at the threshold (``ds = 0``, the velocity decays viscously), and each
        stick -> slip switch resets ``ds`` to 0, so every slipping point has one multiplier 0.
        The translation of mass and slider together (multiplier 1) is left out. The switches
        are located inside a grid of ``steps`` intervals per period and the stick arcs
        integrated by the classical Runge-Kutta scheme (error ~ steps^-4). The motion is the
        point's truncated balance, so the multipliers carry its truncation error.

        Hill's method on the balance's Jacobian treats the stretch accumulated since the last
        slip as periodic: exact for a multiplier 1 (folds), not for multipliers far from it.
        The slipping points of the branch with ``full_harmonics=True`` and friction (the
        ratchet balance) take their ``stable`` flags and exponents from these multipliers
        (with ``steps = 1024``); the odd-harmonic branch keeps Hill's, which gave the same
        verdict at every slipping point of 633 random curves. A point is unstable when the
        largest modulus exceeds 1.

        Example: ``unstable = np.abs(r.floquet_multipliers()[:, 0]) > 1``.
        """
        from . import _core

        n_steps = int(steps)
        if n_steps < 64:
            raise ValueError(f"steps = {steps!r} is invalid: allowed range is steps >= 64")
        one = isinstance(index, (int, np.integer))
        idx = np.arange(len(self.omega)) if index is None else np.atleast_1d(index)
        if idx.size and (idx.min() < -len(self.omega) or idx.max() >= len(self.omega)):
            raise ValueError(
                f"index = {index!r} is invalid: allowed range is -{len(self.omega)} <= index < "
                f"{len(self.omega)}"
            )
        zeros = np.zeros(len(self.omega))
        drift = self.drift_per_cycle if len(self.drift_per_cycle) else zeros
        level = self.level if len(self.level) else zeros
        re, im = _core.mhb_monodromy(
            self.iso,
            self.Z,
            (
                np.ascontiguousarray(self.coefficients[idx]),
                np.ascontiguousarray(self.omega[idx]),
                np.ascontiguousarray(drift[idx], dtype=np.float64),
                np.ascontiguousarray(level[idx], dtype=np.float64),
            ),
            (self.harmonics, self.full_harmonics, self.samples),
            n_steps,
        )
        mu = np.asarray(re) + 1j * np.asarray(im)
        return mu[0] if one else mu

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
        if self.drift_per_cycle.size == len(df):
            df["drift_per_cycle"] = self.drift_per_cycle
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
        Balance all orders 0..H instead of the odd ones. With friction this is the steady-ratchet
        balance: the slider level and the drift per cycle are unknowns (``drift_per_cycle``),
        with the isolator's static load and payload mismatch.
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
    ratchet = bool(full_harmonics) and iso.has_friction
    raw = _continue(
        iso, z, (w_min, w_max), options, (h, bool(full_harmonics), n, bool(stability)), ratchet
    )
    lay = harmonic_orders(h, full_harmonics)
    i1 = _first(lay)
    q = np.asarray(raw.q, dtype=np.float64)
    w = np.asarray(raw.omega, dtype=np.float64)
    xs, xc = q[:, i1], q[:, i1 + 1]
    u1 = np.hypot(xs - z, xc)
    special = [
        _special(iso, z, kind, qs[i1], qs[i1 + 1], om, idx, smooth, refined)
        for kind, qs, om, idx, smooth, refined in raw.special
    ]
    stable, marginal = _stability(_f(raw.max_re), w, stability)
    fl = _floquet(raw.floquet1_re, raw.floquet1_im, raw.floquet2_re, raw.floquet2_im)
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
        stuck=np.asarray(raw.stuck, dtype=bool),
        kink=np.asarray(raw.kink, dtype=bool),
        slip_phases=np.asarray(raw.slip_phases, dtype=np.int64),
        floquet=fl,
        domega_ds=np.asarray(raw.domega_ds, dtype=np.float64),
        iterations=np.asarray(raw.iterations, dtype=np.int64),
        special=special,
        status=str(raw.status),
        message=str(raw.message),
        stats=dict(raw.stats),
        harmonics=h,
        full_harmonics=bool(full_harmonics),
        orders=lay[0],
        samples=int(raw.samples),
        coefficients=q,
        x_pp=np.asarray(raw.x_pp, dtype=np.float64),
        u_pp=np.asarray(raw.u_pp, dtype=np.float64),
        aft_error=np.asarray(raw.aft_error, dtype=np.float64),
        hill_accuracy=np.asarray(raw.hill_accuracy, dtype=np.float64),
        hill_accuracy_dominant=np.asarray(raw.hill_accuracy_dominant, dtype=np.float64),
        drift_per_cycle=np.asarray(
            np.zeros(len(w)) if raw.drift_per_cycle is None else raw.drift_per_cycle,
            dtype=np.float64,
        ),
        level=np.asarray(np.zeros(len(w)) if raw.level is None else raw.level, dtype=np.float64),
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
