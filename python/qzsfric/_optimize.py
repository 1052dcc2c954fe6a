"""Design optimisation over a range of base amplitudes with scipy.optimize, using the design
map's implicit-function sensitivities (``design_map(..., gradients=True)``)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ._design import METRICS, _allowed_names, design_map
from .continuation import ContinuationOptions
from .isolator import Isolator

__all__ = ["DesignOptimum", "optimize_design", "pareto_front", "plot_pareto"]

G = 9.80665  # standard gravity [m/s^2], for the deadweight m g

#: Objectives: the worst case (maximum) of a metric over the amplitudes.
OBJECTIVES = ("peak_T_abs", "peak_T_rel", "stroke", "isolation_onset", "energy_at_peak")
CONSTRAINTS = {
    "isolation_onset_max": "isolation onset at or below this omega [rad/s] at every amplitude",
    "stroke_max": "largest relative amplitude at or below this value [m] at every amplitude",
    "slip_force_over_deadweight": "slip_force >= factor * W, W = static_load, or m g without one",
    "ratchet_free": "with a static load: no stable steady state slips (the payload does not "
    "ratchet) at any amplitude of the range anywhere in the window; True, or a factor f >= 1 "
    "on the largest amplitude",
}


def ratchet_margin(
    design: Isolator, window: tuple[float, float], z_max: float, factor: float = 1.0
) -> float:
    """Relative margin of the ratchet-free constraint [-]: ``Z_free / (factor z_max) - 1``,
    ``Z_free`` [m] the smallest ratchet-free base amplitude over the window (``omega`` [rad/s])
    of the design, ``z_max`` [m] the largest base amplitude of the range. >= 0: no stable
    single-harmonic steady state slips (with a static load: ratchets) at any amplitude up to
    ``z_max`` in the window. -1 when the contact cannot hold the static load at rest
    (static_load >= slip_force)."""
    from ._ratchet import ratchet_free_over_window

    if not design.static_load < design.slip_force:
        return -1.0
    z_free, _ = ratchet_free_over_window(design, window)
    return z_free / (factor * z_max) - 1.0


def deadweight(iso: Isolator) -> float:
    """The deadweight the contact must carry [N]: ``static_load`` when the isolator has one,
    else the payload's weight m g (g = 9.80665 m/s^2), as in the paper's advice that the slip
    force exceed mg."""
    return iso.static_load if iso.static_load > 0 else iso.m * G


@dataclass
class DesignOptimum:
    """The result of :func:`optimize_design`.

    Attributes
    ----------
    isolator : Isolator
        The optimal design.
    x : dict
        Optimal values of the varied parameters [SI].
    fun : float
        Objective there: the worst case of the metric over the amplitudes.
    active : list of str
        Constraints holding with equality at the optimum (within 1e-6 relative), including
        bounds as "<name> lower bound" / "<name> upper bound".
    history : list of (dict, float)
        Every evaluated design and its objective, in order.
    success : bool
        False when scipy did not converge or a constraint is missed at the result.
    message : str
        scipy's message, or which constraint the best design found misses and by how much.
    nfev : int
        Objective evaluations (each one frequency response per amplitude).
    fun_error : float
        With the white-noise objective: the standard error of ``fun`` [m/s^2] (the standard
        deviation of the runs' RMS over sqrt(n_runs)); NaN otherwise.
    """

    isolator: Isolator
    x: dict[str, float]
    fun: float
    active: list[str]
    history: list[tuple[dict[str, float], float]] = field(default_factory=list)
    success: bool = True
    message: str = ""
    nfev: int = 0
    fun_error: float = math.nan


def _amplitudes(excitation: Any, n: int) -> tuple[str, NDArray[np.float64]]:
    if not isinstance(excitation, dict) or len(excitation) != 1:
        raise ValueError(
            f"excitation = {excitation!r} is invalid: allowed are {{'Zhat': (lo, hi)}} or "
            "{'Z': (lo, hi)} [m] (or a list of amplitudes)"
        )
    ((name, spec),) = excitation.items()
    if name not in ("Zhat", "Z"):
        raise ValueError(
            f"excitation key {name!r} is invalid: allowed keys are 'Zhat', 'Z' "
            "(white-noise objectives are not available in optimize_design)"
        )
    v = np.asarray(spec, dtype=float).ravel()
    if v.size == 2 and v[0] < v[1]:
        v = np.linspace(v[0], v[1], n)
    if v.size < 1 or not np.all(np.isfinite(v)) or np.any(v <= 0) or np.any(np.diff(v) <= 0):
        raise ValueError(
            f"excitation {name} = {spec!r} is invalid: allowed are (lo, hi) with 0 < lo < hi, or "
            "increasing positive amplitudes"
        )
    return name, v


def _check_bounds(iso: Isolator, bounds: Any) -> tuple[list[str], list[float], list[float]]:
    """Names and finite ``lo < hi`` of ``bounds``, each end valid for ``iso`` (else ValueError)."""
    if not bounds:
        raise ValueError("bounds = {} is invalid: give at least one parameter (lo, hi)")
    names = list(bounds)
    allowed = _allowed_names()
    lo, hi = [], []
    for k in names:
        if k not in allowed:
            raise ValueError(
                f"bounds name {k!r} is invalid: allowed names are {', '.join(allowed)}"
            )
        b = bounds[k]
        if len(b) != 2 or not (math.isfinite(b[0]) and math.isfinite(b[1]) and b[0] < b[1]):
            raise ValueError(f"bounds {k} = {b!r} is invalid: need finite lo < hi")
        iso.replace(**{k: float(b[0])})
        iso.replace(**{k: float(b[1])})
        lo.append(float(b[0]))
        hi.append(float(b[1]))
    return names, lo, hi


def optimize_design(
    iso: Isolator,
    bounds: dict[str, tuple[float, float]],
    excitation: dict[str, Any],
    objective: str = "peak_T_abs",
    constraints: dict[str, float] | None = None,
    omega: tuple[float, float] | None = None,
    method: str = "slsqp",
    *,
    n_amplitudes: int = 5,
    x0: dict[str, float] | None = None,
    options: ContinuationOptions | None = None,
    seed: int = 0,
    maxiter: int = 60,
    n_start: int = 9,
) -> DesignOptimum:
    """Minimise the worst case of a metric over a range of base amplitudes.

    Parameters
    ----------
    iso : Isolator
        The base design (fields not in ``bounds`` stay fixed).
    bounds : dict
        ``{name: (lo, hi)}`` for the varied Isolator fields, SI units, lo < hi.
    excitation : dict
        ``{"Zhat": (lo, hi)}`` (Z / a) or ``{"Z": (lo, hi)}`` [m]: the range is sampled at
        ``n_amplitudes`` evenly spaced amplitudes (ends included); or a list of amplitudes.
        Or ``{"white_noise": {"S0": ..., "band": (f_lo, f_hi), "duration": ..., "fs": ...,
        "n_runs": ..., "seed": 0}}`` (S0 [(m/s^2)^2/Hz], band [Hz], duration [s], fs [Hz], as
        for :func:`monte_carlo`) with ``objective="rms_acc"``: the mean over ``n_runs`` runs
        of the RMS absolute acceleration [m/s^2] is minimised, every design driven by the
        same realisations (common random numbers: the same seed for every design), so the
        objective is smooth across designs; ``fun_error`` reports its sampling error. Only
        the ``slip_force_over_deadweight`` constraint applies; SLSQP uses central differences
        (step 1e-3 of the scaled bounds).
    objective : str
        A metric of :func:`design_map` (``peak_T_abs``, ``peak_T_rel``, ``stroke``,
        ``isolation_onset``, ``energy_at_peak``); its maximum over the amplitudes is minimised.
        ``"rms_acc"`` with the white-noise excitation.
    constraints : dict, optional
        ``isolation_onset_max`` [rad/s], ``stroke_max`` [m] (each at every amplitude),
        ``slip_force_over_deadweight`` (a factor: slip_force >= factor W, W the static load,
        or m g when the isolator has none) and ``ratchet_free`` (True, or a factor f >= 1):
        with a static load, no stable steady state may slip (the payload would ratchet) at any
        amplitude of the range anywhere in the window, i.e. f times the largest amplitude at
        or below the smallest :func:`ratchet_free_amplitude` over the window (single-harmonic,
        the stuck oscillator's amplitude equation; a design whose static load is not below
        its slip force fails it). Its derivatives are central differences (step 1e-5 of the
        scaled bounds), not implicit-function sensitivities.
    omega : (float, float), optional
        Frequency window [rad/s] (default 0.02 .. 0.4 omega_n of the base design).
    method : str
        ``"slsqp"``: scipy's SLSQP on the epigraph form (minimise t subject to t >= metric at
        every amplitude), with the implicit-function gradients; ``"global"``: scipy's
        ``differential_evolution`` (derivative-free, seeded by ``seed``), for multi-modal cases.
    n_start : int
        SLSQP starts from the best admissible design of a coarse map with ``n_start`` values
        per parameter (at most 4096 designs in all); ``x0`` overrides it.

    Returns
    -------
    DesignOptimum
    """
    from scipy import optimize as so

    if not isinstance(iso, Isolator):
        raise TypeError(f"iso must be a qzsfric.Isolator, got {type(iso).__name__}")
    if isinstance(excitation, dict) and "white_noise" in excitation:
        return _optimize_white_noise(
            iso, bounds, excitation, objective, constraints, method, x0, seed, maxiter
        )
    if objective not in OBJECTIVES:
        raise ValueError(
            f"objective = {objective!r} is invalid: allowed are {', '.join(OBJECTIVES)}"
        )
    if method not in ("slsqp", "global"):
        raise ValueError(f'method = {method!r} is invalid: allowed values are "slsqp", "global"')
    names, lo, hi = _check_bounds(iso, bounds)
    lo_a, hi_a = np.array(lo), np.array(hi)
    cons = dict(constraints or {})
    if cons.get("ratchet_free") is False:
        del cons["ratchet_free"]
    for k, v in cons.items():
        if k not in CONSTRAINTS:
            raise ValueError(f"constraint {k!r} is invalid: allowed are {', '.join(CONSTRAINTS)}")
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise ValueError(f"constraint {k} = {v!r} is invalid: allowed range is 0 < value < inf")
        if k == "ratchet_free" and v < 1:
            raise ValueError(
                f"constraint ratchet_free = {v!r} is invalid: allowed are True or a factor >= 1"
            )
    if "ratchet_free" in cons:
        if iso.static_load == 0 and "static_load" not in names:
            raise ValueError(
                "constraint ratchet_free needs a static load: static_load = 0.0 is invalid, "
                "allowed range is 0 < static_load < slip_force [N] (e.g. iso.with_deadweight())"
            )
        if iso.payload_mismatch != 0 or "payload_mismatch" in names:
            raise ValueError(
                f"constraint ratchet_free needs the design payload: payload_mismatch = "
                f"{iso.payload_mismatch!r} (or varied) is invalid, allowed value is 0 [N]"
            )
    zname, zs = _amplitudes(excitation, n_amplitudes)
    window = omega or (0.02 * iso.omega_n, 0.4 * iso.omega_n)
    # the deadweight constraint is linear in (slip_force, m): refuse it up front when no design
    # within the bounds can meet it
    if "slip_force_over_deadweight" in cons:
        fac = cons["slip_force_over_deadweight"]
        sf_max = hi_a[names.index("slip_force")] if "slip_force" in names else iso.slip_force
        # the smallest deadweight within the bounds (it grows with m and static_load)
        lows = {k: lo_a[j] for j, k in enumerate(names) if k in ("m", "static_load")}
        w_min = deadweight(iso.replace(**lows))
        if sf_max < fac * w_min:
            raise ValueError(
                f"constraint slip_force_over_deadweight = {fac} is infeasible: the largest slip "
                f"force {sf_max:g} N is {fac * w_min - sf_max:.4g} N below "
                f"{fac} x the deadweight {w_min:.4g} N = {fac * w_min:.4g} N"
            )

    history: list[tuple[dict[str, float], float]] = []
    cache: dict[tuple[float, ...], Any] = {}
    rcache: dict[tuple[float, ...], float] = {}

    def ratchet(s: NDArray[np.float64]) -> float:
        """The ratchet-free margin of the design at scaled s (cached)."""
        s = np.clip(np.asarray(s, dtype=float), 0.0, 1.0)
        key = tuple(float(v) for v in s)
        if key not in rcache:
            p = unscale(s)
            d = iso.replace(**{k: float(v) for k, v in zip(names, p, strict=True)})
            z_max = float(np.max(zs)) * (d.a if zname == "Zhat" else 1.0)
            rcache[key] = ratchet_margin(d, window, z_max, float(cons["ratchet_free"]))
        return rcache[key]

    def ratchet_jac(s: NDArray[np.float64]) -> NDArray[np.float64]:
        h = 1e-5
        g = np.zeros(len(names))
        for j in range(len(names)):
            e = np.zeros(len(names))
            e[j] = h
            a, b = np.clip(s - e, 0.0, 1.0), np.clip(s + e, 0.0, 1.0)
            g[j] = (ratchet(b) - ratchet(a)) / (b[j] - a[j])
        return g

    def unscale(s: NDArray[np.float64]) -> NDArray[np.float64]:
        return lo_a + np.clip(s, 0.0, 1.0) * (hi_a - lo_a)

    def evaluate(s: NDArray[np.float64]) -> Any:
        key = tuple(float(v) for v in s)
        if key in cache:
            return cache[key]
        p = unscale(np.asarray(s))
        design = iso.replace(**{k: float(v) for k, v in zip(names, p, strict=True)})
        ds = design_map(
            design,
            vary={k: [float(v)] for k, v in zip(names, p, strict=True)},
            omega=window,
            gradients=(method == "slsqp"),
            progress=False,
            options=options,
            **{zname: zs},
        )
        cache[key] = (design, ds, p)
        vals = ds[objective].values.ravel()
        history.append(({k: float(v) for k, v in zip(names, p, strict=True)}, float(np.max(vals))))
        return cache[key]

    def metric(ds: Any, m: str) -> NDArray[np.float64]:
        return ds[m].values.ravel()

    def grad(ds: Any, m: str) -> NDArray[np.float64]:
        # d metric / d s_j at every amplitude (the map's implicit-function sensitivities)
        return np.stack(
            [ds[f"d_{m}_d_{k}"].values.ravel() * (hi_a[j] - lo_a[j]) for j, k in enumerate(names)],
            axis=1,
        )

    nfev = 0
    if method == "slsqp":
        # epigraph form in scaled variables s in [0, 1]^n and t: minimise t
        n = len(names)
        # start from the best admissible design of a coarse map over the bounds: the worst
        # case over the amplitudes is flat where the worst amplitude stays stuck (there the
        # slip force has no effect), and a gradient method cannot leave such a plateau
        s0 = _coarse_start(
            iso, names, lo_a, hi_a, zname, zs, window, objective, cons, options, n_start
        )
        if x0:
            s0 = np.array([(x0[k] - lo_a[j]) / (hi_a[j] - lo_a[j]) for j, k in enumerate(names)])
        d0, ds0, _ = evaluate(s0)
        t0 = float(np.max(metric(ds0, objective)))
        scale = abs(t0) if t0 else 1.0

        def f(v: NDArray[np.float64]) -> float:
            return float(v[-1])

        def fprime(v: NDArray[np.float64]) -> NDArray[np.float64]:
            g = np.zeros(n + 1)
            g[-1] = 1.0
            return g

        grads: dict[tuple[float, ...], dict[str, NDArray[np.float64]]] = {}

        def gcache(s: NDArray[np.float64], m: str) -> NDArray[np.float64]:
            key = tuple(float(v) for v in s)
            _, ds, _ = evaluate(s)
            grads.setdefault(key, {})
            if m not in grads[key]:
                grads[key][m] = grad(ds, m)
            return grads[key][m]

        ineq = []

        def epi(v: NDArray[np.float64]) -> NDArray[np.float64]:
            _, ds, _ = evaluate(v[:-1])
            return (v[-1] - metric(ds, objective)) / scale

        def epi_jac(v: NDArray[np.float64]) -> NDArray[np.float64]:
            g = gcache(v[:-1], objective)
            return np.hstack([-g / scale, np.full((len(zs), 1), 1.0 / scale)])

        ineq.append({"type": "ineq", "fun": epi, "jac": epi_jac})
        for cname, metric_name in (
            ("isolation_onset_max", "isolation_onset"),
            ("stroke_max", "stroke"),
        ):
            if cname in cons:
                lim = float(cons[cname])

                def c(v: NDArray[np.float64], m: str = metric_name, lim: float = lim) -> Any:
                    _, ds, _ = evaluate(v[:-1])
                    return (lim - metric(ds, m)) / lim

                def cj(v: NDArray[np.float64], m: str = metric_name, lim: float = lim) -> Any:
                    return np.hstack([-gcache(v[:-1], m) / lim, np.zeros((len(zs), 1))])

                ineq.append({"type": "ineq", "fun": c, "jac": cj})
        if "slip_force_over_deadweight" in cons:
            fac = cons["slip_force_over_deadweight"]

            def dw(v: NDArray[np.float64]) -> float:
                p = unscale(v[:-1])
                sf = p[names.index("slip_force")] if "slip_force" in names else iso.slip_force
                w = deadweight(iso.replace(**dict(zip(names, map(float, p), strict=True))))
                return float((sf - fac * w) / (fac * w))

            ineq.append({"type": "ineq", "fun": dw})
        if "ratchet_free" in cons:
            ineq.append(
                {
                    "type": "ineq",
                    "fun": lambda v: ratchet(v[:-1]),
                    "jac": lambda v: np.append(ratchet_jac(v[:-1]), 0.0),
                }
            )
        res = so.minimize(
            f,
            np.append(s0, t0 * 1.0),
            jac=fprime,
            method="SLSQP",
            bounds=[(0.0, 1.0)] * n + [(None, None)],
            constraints=ineq,
            options={"maxiter": maxiter, "ftol": 1e-10},
        )
        s_opt = np.clip(res.x[:-1], 0.0, 1.0)
        success, message, nfev = bool(res.success), str(res.message), int(res.nfev)
    else:
        n = len(names)

        def obj(s: NDArray[np.float64]) -> float:
            _, ds, _ = evaluate(s)
            v = metric(ds, objective)
            pen = 0.0
            for cname, mname in (
                ("isolation_onset_max", "isolation_onset"),
                ("stroke_max", "stroke"),
            ):
                if cname in cons:
                    viol = np.maximum(metric(ds, mname) / cons[cname] - 1.0, 0.0)
                    pen += float(np.sum(np.nan_to_num(viol, nan=1.0)))
            return float(np.max(v)) * (1.0 + 1e3 * pen)

        nlc = []
        if "slip_force_over_deadweight" in cons:
            fac = cons["slip_force_over_deadweight"]

            def dw(s: NDArray[np.float64]) -> float:
                p = unscale(s)
                sf = p[names.index("slip_force")] if "slip_force" in names else iso.slip_force
                w = deadweight(iso.replace(**dict(zip(names, map(float, p), strict=True))))
                return float(sf - fac * w)

            nlc.append(so.NonlinearConstraint(dw, 0.0, np.inf))
        if "ratchet_free" in cons:
            nlc.append(so.NonlinearConstraint(ratchet, 0.0, np.inf))
        res = so.differential_evolution(
            obj,
            [(0.0, 1.0)] * n,
            seed=seed,
            maxiter=maxiter,
            tol=1e-8,
            polish=False,
            constraints=nlc,
        )
        s_opt = np.clip(res.x, 0.0, 1.0)
        success, message, nfev = bool(res.success), str(res.message), int(res.nfev)

    design, ds, p = evaluate(s_opt)
    fun = float(np.max(metric(ds, objective)))
    # an infeasible problem: say which constraint the best design found misses, and by how much
    missed = []
    for cname, mname, unit in (
        ("isolation_onset_max", "isolation_onset", "rad/s"),
        ("stroke_max", "stroke", "m"),
    ):
        if cname in cons:
            worst_c = float(np.max(metric(ds, mname)))
            if not worst_c <= cons[cname] * (1 + 1e-6):
                missed.append(
                    f"{cname} = {cons[cname]:g} missed by {worst_c - cons[cname]:.4g} {unit}"
                )
    if "ratchet_free" in cons:
        r = ratchet(s_opt)
        if r < -1e-6:
            z_max = float(np.max(zs)) * (design.a if zname == "Zhat" else 1.0)
            missed.append(
                f"ratchet_free missed: the ratchet-free amplitude is {-r:.3g} (relative) below "
                f"{float(cons['ratchet_free']):g} x the largest amplitude {z_max:.4g} m"
            )
    if missed:
        success = False
        message = "infeasible: at the best design found " + "; ".join(missed)
    active = []
    for j, k in enumerate(names):
        if s_opt[j] <= 1e-6:
            active.append(f"{k} lower bound")
        elif s_opt[j] >= 1 - 1e-6:
            active.append(f"{k} upper bound")
    for cname, mname in (("isolation_onset_max", "isolation_onset"), ("stroke_max", "stroke")):
        if cname in cons and np.max(metric(ds, mname)) >= cons[cname] * (1 - 1e-6):
            active.append(cname)
    if "slip_force_over_deadweight" in cons:
        fac = cons["slip_force_over_deadweight"]
        if design.slip_force <= fac * deadweight(design) * (1 + 1e-6):
            active.append("slip_force_over_deadweight")
    if "ratchet_free" in cons and abs(ratchet(s_opt)) <= 1e-6:
        active.append("ratchet_free")
    return DesignOptimum(
        isolator=design,
        x={k: float(v) for k, v in zip(names, p, strict=True)},
        fun=fun,
        active=active,
        history=history,
        success=success,
        message=message,
        nfev=nfev,
    )


def _admissible(
    ds: Any,
    cons: dict[str, float],
    base: Isolator,
    zname: str,
    window: tuple[float, float] | None = None,
) -> NDArray[np.bool_]:
    """Per design of a map (reduced over the amplitudes): every constraint met (the
    ratchet-free one needs the window [rad/s])."""
    ok = np.isfinite(ds["peak_T_abs"].values)
    if "isolation_onset_max" in cons:
        ok &= ds["isolation_onset"].values <= cons["isolation_onset_max"]
    if "stroke_max" in cons:
        ok &= ds["stroke"].values <= cons["stroke_max"]
    ok = ok.all(axis=-1)
    if "slip_force_over_deadweight" in cons:
        fac = cons["slip_force_over_deadweight"]
        dims = [d for d in ds["peak_T_abs"].dims if d != zname]
        grids = np.meshgrid(*[ds[d].values for d in dims], indexing="ij")
        it = np.nditer(grids[0], flags=["multi_index"])
        for _ in it:
            idx = it.multi_index
            d = base.replace(**{k: float(g[idx]) for k, g in zip(dims, grids, strict=True)})
            ok[idx] &= d.slip_force >= fac * deadweight(d)
    if "ratchet_free" in cons:
        assert window is not None
        dims = [d for d in ds["peak_T_abs"].dims if d != zname]
        grids = np.meshgrid(*[ds[d].values for d in dims], indexing="ij")
        zmax = float(np.max(ds[zname].values))
        it = np.nditer(grids[0], flags=["multi_index"])
        for _ in it:
            idx = it.multi_index
            if not ok[idx]:
                continue
            d = base.replace(**{k: float(g[idx]) for k, g in zip(dims, grids, strict=True)})
            z_max = zmax * (d.a if zname == "Zhat" else 1.0)
            ok[idx] &= ratchet_margin(d, window, z_max, float(cons["ratchet_free"])) >= 0
    return ok


def _coarse_start(
    iso: Isolator,
    names: list[str],
    lo: NDArray[np.float64],
    hi: NDArray[np.float64],
    zname: str,
    zs: NDArray[np.float64],
    window: tuple[float, float],
    objective: str,
    cons: dict[str, float],
    options: ContinuationOptions | None,
    n_start: int,
) -> NDArray[np.float64]:
    k = max(2, min(int(n_start), int(4096 ** (1 / len(names)))))
    axes = {name: np.linspace(lo[j], hi[j], k) for j, name in enumerate(names)}
    ds = design_map(iso, vary=axes, omega=window, progress=False, options=options, **{zname: zs})
    worst = ds[objective].max(dim=zname).values
    ok = _admissible(ds, cons, iso, zname, window)
    score = np.where(ok & np.isfinite(worst), worst, np.inf)
    if not np.isfinite(score).any():
        return np.full(len(names), 0.5)
    idx = np.unravel_index(int(np.argmin(score)), score.shape)
    return np.array([idx[j] / (k - 1) for j in range(len(names))], dtype=float)


def pareto_front(
    iso: Isolator,
    vary: dict[str, Any],
    excitation: dict[str, Any],
    objectives: tuple[str, str] = ("peak_T_abs", "isolation_onset"),
    omega: tuple[float, float] | None = None,
    *,
    n_amplitudes: int = 5,
    progress: bool = False,
) -> Any:
    """The designs of a map that no other design beats in both objectives (each the worst case
    over the amplitudes, both minimised), as a pandas DataFrame sorted by the first objective
    (``attrs["objectives"]`` names the two; :func:`plot_pareto` draws it).

    ``vary``: as for :func:`design_map`; ``excitation``: as for :func:`optimize_design`.
    Designs whose objective is NaN (failed entries) are left out; ``isolation_onset`` = inf
    (no isolation in the window) stays, as the worst value.
    """
    for o in objectives:
        if o not in METRICS:
            raise ValueError(f"objective {o!r} is invalid: allowed are {', '.join(METRICS)}")
    zname, zs = _amplitudes(excitation, n_amplitudes)
    window = omega or (0.02 * iso.omega_n, 0.4 * iso.omega_n)
    ds = design_map(iso, vary=vary, omega=window, progress=progress, **{zname: zs})
    return front_of_map(ds, objectives, zname)[0]


def front_of_map(ds: Any, objectives: tuple[str, str], zname: str) -> tuple[Any, Any]:
    """(front, designs) of a design map: ``designs`` every design with both objectives (the
    worst case over the dimension ``zname``) not NaN, ``front`` its non-dominated rows sorted by
    the first objective. Both DataFrames carry ``attrs["objectives"]``."""
    import pandas as pd

    for o in objectives:
        if o not in METRICS and o not in ds.data_vars:
            raise ValueError(f"objective {o!r} is invalid: allowed are {', '.join(METRICS)}")
    if len(objectives) != 2 or objectives[0] == objectives[1]:
        raise ValueError(
            f"objectives = {tuple(objectives)!r} is invalid: allowed are two different metrics"
        )

    def worst(o: str) -> Any:  # a variable without the amplitude dimension (e.g. rms_acc) as is
        v = ds[o]
        return (v.max(dim=zname) if zname in v.dims else v).to_dataframe()

    a = worst(objectives[0])
    b = worst(objectives[1])
    df = a.join(b).reset_index()
    df = df.dropna(subset=list(objectives))
    df = pd.DataFrame(df).reset_index(drop=True)
    f1, f2 = df[objectives[0]].to_numpy(), df[objectives[1]].to_numpy()
    keep = np.ones(len(df), dtype=bool)
    for i in range(len(df)):
        dom = (f1 <= f1[i]) & (f2 <= f2[i]) & ((f1 < f1[i]) | (f2 < f2[i]))
        keep[i] = not dom.any()
    front = pd.DataFrame(df[keep]).sort_values(objectives[0]).reset_index(drop=True)
    front.attrs["objectives"] = list(objectives)
    df.attrs["objectives"] = list(objectives)
    return front, df


def plot_pareto(
    front: Any,
    x: str | None = None,
    y: str | None = None,
    ax: Any = None,
    *,
    designs: Any = None,
    label: str | None = None,
) -> Any:
    """Plot a Pareto front (the DataFrame of :func:`pareto_front`): its designs as markers
    joined in the order of ``x``, optionally over all designs of the map (grey dots).

    Parameters
    ----------
    front : pandas.DataFrame
        The front, one row per design, with the two objective columns.
    x, y : str, optional
        The columns on the axes (default the front's two objectives, ``front.attrs
        ["objectives"]``, as :func:`pareto_front` sets them). Units follow the metric:
        ``peak_T_abs``, ``peak_T_rel`` [-], ``isolation_onset`` [rad/s], ``stroke`` [m],
        ``energy_at_peak`` [J] (listed in ``qzsfric._design.METRICS``).
    ax : matplotlib Axes, optional
        Where to draw (default a new figure).
    designs : pandas.DataFrame, optional
        Every design of the map with the same columns (the dominated ones drawn grey).
        Points with an infinite coordinate (``isolation_onset`` = inf) cannot be drawn and
        are left out of the picture.
    label : str, optional
        Legend label of the front.

    Returns
    -------
    matplotlib Axes
    """
    import matplotlib.pyplot as plt

    objs = list(front.attrs.get("objectives", []))
    if x is None or y is None:
        if len(objs) != 2:
            raise ValueError(
                "x and y are needed: the front carries no attrs['objectives'] (give x= and y=)"
            )
        x = objs[0] if x is None else x
        y = objs[1] if y is None else y
    for name, col in (("x", x), ("y", y)):
        if col not in front.columns:
            raise ValueError(
                f"{name} = {col!r} is invalid: allowed are the front's columns "
                + ", ".join(map(str, front.columns))
            )
    if ax is None:
        _, ax = plt.subplots(figsize=(6.4, 4.8), constrained_layout=True)

    def finite(df: Any) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        xv = np.asarray(df[x], dtype=float)
        yv = np.asarray(df[y], dtype=float)
        ok = np.isfinite(xv) & np.isfinite(yv)
        return xv[ok], yv[ok]

    if designs is not None:
        ax.plot(*finite(designs), ".", color="0.75", ms=4, label="designs of the map", zorder=1)
    ax.plot(
        *finite(front.sort_values(x)),
        "o-",
        color="C3",
        ms=5,
        lw=1.2,
        label=label or "Pareto front",
        zorder=2,
    )

    def unit(c: str) -> str:
        u = METRICS[c][0] if c in METRICS else ""
        return f"{c} [{u}]" if u and u != "-" else c

    ax.set_xlabel(unit(x))
    ax.set_ylabel(unit(y))
    ax.legend(fontsize=8)
    return ax


#: Keys of the white-noise excitation of :func:`optimize_design`.
_WHITE_NOISE_KEYS = ("S0", "band", "duration", "fs", "n_runs", "seed")


def _optimize_white_noise(
    iso: Isolator,
    bounds: dict[str, tuple[float, float]],
    excitation: dict[str, Any],
    objective: str,
    constraints: dict[str, float] | None,
    method: str,
    x0: dict[str, float] | None,
    seed: int,
    maxiter: int,
) -> DesignOptimum:
    """``optimize_design`` of the mean RMS absolute acceleration under white noise, by Monte
    Carlo with common random numbers (the same runs for every design)."""
    from scipy import optimize as so

    from .montecarlo import monte_carlo

    if not isinstance(iso, Isolator):
        raise TypeError(f"iso must be a qzsfric.Isolator, got {type(iso).__name__}")
    if len(excitation) != 1 or not isinstance(excitation["white_noise"], dict):
        raise ValueError(
            f"excitation = {excitation!r} is invalid: allowed is {{'white_noise': {{S0, band, "
            "duration, fs, n_runs, seed}}"
        )
    wn = dict(excitation["white_noise"])
    for k in wn:
        if k not in _WHITE_NOISE_KEYS:
            raise ValueError(
                f"white_noise key {k!r} is invalid: allowed are {', '.join(_WHITE_NOISE_KEYS)}"
            )
    if "S0" not in wn:
        raise ValueError("white_noise needs S0 [(m/s^2)^2/Hz]")
    n_runs = wn.pop("n_runs", 16)
    if isinstance(n_runs, bool) or not isinstance(n_runs, (int, np.integer)) or n_runs < 2:
        raise ValueError(f"white_noise n_runs = {n_runs!r} is invalid: allowed are integers >= 2")
    if objective != "rms_acc":
        raise ValueError(
            f"objective = {objective!r} is invalid with white-noise excitation: allowed is "
            '"rms_acc"'
        )
    if method not in ("slsqp", "global"):
        raise ValueError(f'method = {method!r} is invalid: allowed values are "slsqp", "global"')
    cons = dict(constraints or {})
    for k, v in cons.items():
        if k != "slip_force_over_deadweight":
            raise ValueError(
                f"constraint {k!r} is invalid with white-noise excitation: allowed is "
                "slip_force_over_deadweight"
            )
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise ValueError(f"constraint {k} = {v!r} is invalid: allowed range is 0 < value < inf")
    names, lo, hi = _check_bounds(iso, bounds)
    lo_a, hi_a = np.array(lo), np.array(hi)
    history: list[tuple[dict[str, float], float]] = []
    cache: dict[tuple[float, ...], tuple[float, float]] = {}

    def design_at(s: NDArray[np.float64]) -> Isolator:
        p = lo_a + np.clip(s, 0.0, 1.0) * (hi_a - lo_a)
        return iso.replace(**{k: float(v) for k, v in zip(names, p, strict=True)})

    def evaluate(s: NDArray[np.float64]) -> tuple[float, float]:
        s = np.clip(np.asarray(s, dtype=float), 0.0, 1.0)
        key = tuple(float(v) for v in s)
        if key not in cache:
            d = design_at(s)
            mc = monte_carlo(d, int(n_runs), progress=False, **wn)
            rms = np.asarray(mc.rms, dtype=float)
            cache[key] = (float(rms.mean()), float(rms.std(ddof=1) / math.sqrt(rms.size)))
            history.append(({k: float(getattr(d, k)) for k in names}, cache[key][0]))
        return cache[key]

    def dw(s: NDArray[np.float64]) -> float:
        d = design_at(s)
        fac = cons["slip_force_over_deadweight"]
        return float((d.slip_force - fac * deadweight(d)) / (fac * deadweight(d)))

    n = len(names)
    s0 = np.full(n, 0.5)
    if x0:
        s0 = np.array([(x0[k] - lo_a[j]) / (hi_a[j] - lo_a[j]) for j, k in enumerate(names)])
    if method == "slsqp":
        scale = evaluate(s0)[0] or 1.0
        h = 1e-3

        def f(s: NDArray[np.float64]) -> float:
            return evaluate(s)[0] / scale

        def fprime(s: NDArray[np.float64]) -> NDArray[np.float64]:
            g = np.zeros(n)
            for j in range(n):
                e = np.zeros(n)
                e[j] = h
                a, b = np.clip(s - e, 0.0, 1.0), np.clip(s + e, 0.0, 1.0)
                g[j] = (f(b) - f(a)) / (b[j] - a[j])
            return g

        ineq = [{"type": "ineq", "fun": dw}] if cons else []
        res = so.minimize(
            f,
            s0,
            jac=fprime,
            method="SLSQP",
            bounds=[(0.0, 1.0)] * n,
            constraints=ineq,
            options={"maxiter": maxiter, "ftol": 1e-8},
        )
    else:
        nlc = [so.NonlinearConstraint(dw, 0.0, np.inf)] if cons else []
        res = so.differential_evolution(
            lambda s: evaluate(s)[0],
            [(0.0, 1.0)] * n,
            seed=seed,
            maxiter=maxiter,
            tol=1e-8,
            polish=False,
            constraints=nlc,
        )
    s_opt = np.clip(res.x, 0.0, 1.0)
    design = design_at(s_opt)
    fun, err = evaluate(s_opt)
    active = []
    for j, k in enumerate(names):
        if s_opt[j] <= 1e-6:
            active.append(f"{k} lower bound")
        elif s_opt[j] >= 1 - 1e-6:
            active.append(f"{k} upper bound")
    success, message = bool(res.success), str(res.message)
    if cons:
        if dw(s_opt) < -1e-6:
            success = False
            message = "infeasible: slip_force_over_deadweight missed at the best design found"
        elif abs(dw(s_opt)) <= 1e-6:
            active.append("slip_force_over_deadweight")
    return DesignOptimum(
        isolator=design,
        x={k: float(getattr(design, k)) for k in names},
        fun=fun,
        active=active,
        history=history,
        success=success,
        message=message,
        nfev=len(history),
        fun_error=err,
    )
