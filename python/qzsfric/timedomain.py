"""Event-located time integration of the QZS dry-friction isolator (paper sections 3 and 5).

The Rust core integrates the relative motion u = x - z,

    m u'' + c u' + F = -m z'',

with an event-located Dormand-Prince 5(4) method: the contact sticks (slip w constant,
F = g(u - w)) or slips (|F| = slip_force, spring deflection frozen, w' = u'); stick -> slip when
|g(u - w)| reaches the slip force, slip -> stick when u' changes sign (errata item 13). Every
switch is located on the dense output to near machine precision, including two crossings inside
one step, grazing the threshold and short stick intervals. All quantities are SI.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field, fields, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _core
from .isolator import Isolator
from .random import _band_limited_x

__all__ = [
    "HarmonicBase",
    "PayloadSlidesWarning",
    "SampledBase",
    "Summary",
    "Sweep",
    "Runs",
    "Trajectory",
    "friction_force_history",
    "harmonic_base",
    "paper_omegas",
    "sampled_base",
    "simulate",
    "simulate_many",
    "steady_hysteresis_loop",
    "stepped_sine",
]

_F = NDArray[np.float64]


# -- validation helpers ---------------------------------------------------------------------
def _real(name: str, v: Any) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
        raise TypeError(f"{name} must be a real number, got {type(v).__name__} {v!r}")
    return float(v)


def _positive(name: str, v: Any, unit: str, allow_inf: bool = False) -> float:
    x = _real(name, v)
    ok = x > 0 and (math.isfinite(x) or (allow_inf and x == math.inf))
    if not ok:
        hi = "inf" if allow_inf else "inf (finite)"
        raise ValueError(f"{name} = {x!r} is invalid: allowed range is 0 < {name} < {hi} [{unit}]")
    return x


def _int(name: str, v: Any, lo: int, hi: int) -> int:
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)):
        raise TypeError(f"{name} must be an integer, got {type(v).__name__} {v!r}")
    if not lo <= int(v) <= hi:
        raise ValueError(
            f"{name} = {v!r} is invalid: allowed range is integers {lo} <= {name} <= {hi}"
        )
    return int(v)


def _check_iso(iso: object) -> Isolator:
    if not isinstance(iso, Isolator):
        raise TypeError(f"iso must be a qzsfric.Isolator, got {type(iso).__name__}")
    _warn_if_sliding(iso)
    return iso


class PayloadSlidesWarning(UserWarning):
    """The contact cannot hold the payload at rest: the time domain integrates the slide."""


def _warn_if_sliding(iso: Isolator, stacklevel: int = 4) -> None:
    """Warns when the contact cannot hold the static load (or the actual payload) at rest."""
    if not iso.has_friction:
        return
    if iso.static_load >= iso.slip_force:
        warnings.warn(
            f"the payload slides: static_load = {iso.static_load!r} N >= slip_force = "
            f"{iso.slip_force!r} N, the contact cannot hold it at rest (integrating anyway)",
            PayloadSlidesWarning,
            stacklevel=stacklevel,
        )
    elif abs(iso.static_load + iso.payload_mismatch) >= iso.slip_force:
        warnings.warn(
            f"the payload slides: |static_load + payload_mismatch| = "
            f"{abs(iso.static_load + iso.payload_mismatch)!r} N >= slip_force = "
            f"{iso.slip_force!r} N, the contact cannot hold it at rest (integrating anyway)",
            PayloadSlidesWarning,
            stacklevel=stacklevel,
        )


def _tolerances(rtol: Any, atol: Any, max_step: Any) -> tuple[float, float, float]:
    r = _real("rtol", rtol)
    if not (1e-14 <= r < 1.0):
        raise ValueError(f"rtol = {r!r} is invalid: allowed range is 1e-14 <= rtol < 1")
    a = _positive("atol", atol, "m, m/s")
    h = _positive("max_step", max_step, "s", allow_inf=True)
    return r, a, h


# -- excitations ----------------------------------------------------------------------------
@dataclass(frozen=True)
class HarmonicBase:
    """Harmonic base displacement z = Z sin(omega t).

    Attributes
    ----------
    Z : float
        Amplitude [m].
    omega : float
        Circular frequency [rad/s].
    """

    Z: float
    omega: float

    @property
    def period(self) -> float:
        """2 pi / omega [s]."""
        return 2.0 * math.pi / self.omega

    def acc_at(self, t: ArrayLike) -> _F:
        """Base acceleration z''(t) = -Z omega^2 sin(omega t) [m/s^2]."""
        return -self.Z * self.omega**2 * np.sin(self.omega * np.asarray(t, dtype=float))


@dataclass(frozen=True, eq=False)
class SampledBase:
    """Sampled base ACCELERATION at rate fs from t = 0, linear in between (first-order hold).

    The integrator ends a step at every sample time, so the kinks of the interpolant never fall
    inside a step. The base displacement reported in ``x = u + z`` ASSUMES the base at rest at
    t = 0: it is the exact double integral of the interpolated acceleration with z(0) = z'(0) =
    0, so it drifts like ``z'(0) t`` with any velocity the base really had at t = 0 and like
    ``t^2`` with any mean in ``acc`` (twice-integrated measured samples always drift). The
    relative motion ``u``, the force and the absolute acceleration ``acc`` of the mass do not
    depend on this assumption; compare those, or pass a :func:`qzsfric.white_noise` record,
    whose band-limited displacement does not drift.

    Attributes
    ----------
    acc : ndarray
        Samples [m/s^2], at least two.
    fs : float
        Sample rate [Hz].
    """

    acc: _F
    fs: float

    @property
    def duration(self) -> float:
        """Time of the last sample [s]."""
        return (self.acc.size - 1) / self.fs

    @property
    def t(self) -> _F:
        """Sample times [s]."""
        return np.arange(self.acc.size) / self.fs


def harmonic_base(Z: float, omega: float) -> HarmonicBase:
    """Harmonic base motion z = Z sin(omega t).

    Parameters
    ----------
    Z : float
        Base displacement amplitude [m], 0 <= Z < inf.
    omega : float
        Circular frequency [rad/s], 0 < omega < inf.
    """
    z = _real("Z", Z)
    if not (math.isfinite(z) and z >= 0):
        raise ValueError(f"Z = {z!r} is invalid: allowed range is 0 <= Z < inf [m]")
    return HarmonicBase(z, _positive("omega", omega, "rad/s"))


def sampled_base(acc: ArrayLike, fs: float) -> SampledBase:
    """Base acceleration samples ``acc`` [m/s^2] at rate ``fs`` [Hz], linear in between.

    The base is assumed at rest at t = 0 (z(0) = z'(0) = 0) for the absolute displacement
    ``x`` (see :class:`SampledBase`); ``u``, the force and ``acc`` do not depend on it.

    Raises ValueError for fewer than two samples, non-finite samples, or fs outside (0, inf).
    """
    f = _positive("fs", fs, "Hz")
    try:
        a = np.array(acc, dtype=np.float64, copy=True)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"acc must be an array of floats, got {type(acc).__name__}") from exc
    if a.ndim != 1:
        raise ValueError(f"acc must be one-dimensional, got shape {a.shape}")
    if a.size < 2:
        raise ValueError(f"len(acc) = {a.size} is invalid: allowed range is at least 2 samples")
    bad = ~np.isfinite(a)
    if bad.any():
        i = int(np.argmax(bad))
        raise ValueError(f"acc[{i}] = {a[i]!r} is invalid: allowed range is finite values [m/s^2]")
    a.setflags(write=False)
    return SampledBase(a, f)


def _as_base(exc: object) -> object:
    """A :func:`qzsfric.white_noise` record is a sampled base acceleration."""
    from .random import NoiseExcitation  # random imports nothing from here; no cycle

    if isinstance(exc, NoiseExcitation):  # with the stream's next sample: runs to its duration
        return SampledBase(np.ascontiguousarray(exc._samples(), dtype=np.float64), float(exc.fs))
    return exc


def _check_exc(exc: object) -> HarmonicBase | SampledBase:
    """The excitation as the core reads it (a HarmonicBase, or a SampledBase whose ``acc`` is a
    contiguous float64 array), or a TypeError naming ``exc``."""
    if isinstance(exc, HarmonicBase):
        return exc
    if isinstance(exc, SampledBase):
        acc = np.ascontiguousarray(exc.acc, dtype=np.float64)
        return exc if acc is exc.acc else SampledBase(acc, exc.fs)
    raise TypeError(
        "exc must come from qzsfric.harmonic_base, qzsfric.sampled_base or qzsfric.white_noise, "
        f"got {type(exc).__name__}"
    )


# -- what crosses to the core (rust/src/bindings/ode.rs reads these attributes) -------------
@dataclass
class _Ode:
    """Integrator settings, validated: tolerances, step bounds and the Runge-Kutta pair."""

    rtol: float
    atol: float
    max_step: float
    max_steps: int
    method: object  # as the caller passed it: the core checks it (the one place)


@dataclass
class _Run:
    """One run's settings, validated (``t_stat``/``harmonic_cycles``: summaries only)."""

    t_end: float
    fs_out: float | None
    initial: tuple[float, float, float]
    ode: _Ode
    log_events: bool = False
    t_stat: float = 0.0
    harmonic_cycles: float = 1.0


@dataclass
class _Sweep:
    """The stepped-sine protocol, validated."""

    settle_cycles: int
    record_cycles: int
    samples_per_cycle: int
    until_converged: bool
    conv_tol: float
    max_cycles: int
    history_per_cycle: int
    ode: _Ode


@dataclass
class _Parallel:
    """Threads (0: all cores) and runs interleaved per thread."""

    threads: int
    lanes: int


_STATS_FIELDS = (
    "accepted",
    "rejected",
    "rhs_evals",
    "stick_to_slip",
    "slip_to_stick",
    "kept",
    "events",
    "breaks",
    "slip_time",
    "high_order",
    "handed",
)
_TRAJECTORY_FIELDS = ("t", "x", "u", "v", "w", "force", "acc", "slipping")
_EVENT_FIELDS = ("t", "u", "v", "from_mode", "to_mode")
_HISTORY_FIELDS = ("t", "omega", "u", "x", "w", "force")


def _stats(st: _core.Stats) -> dict[str, Any]:
    return {k: getattr(st, k) for k in _STATS_FIELDS}


def _trajectory(
    noise: object, tr: object, st: _core.Stats, ev: _core.Events | None = None
) -> Trajectory:
    if not isinstance(tr, _core.Trajectory):
        raise TypeError(f"the core returned {type(tr).__name__} for a trajectory")
    d = {k: getattr(tr, k) for k in _TRAJECTORY_FIELDS}
    events = {} if ev is None else {k: getattr(ev, k) for k in _EVENT_FIELDS}
    return Trajectory(**_band_limited_x(noise, d), stats=_stats(st), events=events)


def _summary(s: object, st: _core.Stats) -> Summary:
    if not isinstance(s, _core.Summary):
        raise TypeError(f"the core returned {type(s).__name__} for a summary")
    d = {f.name: getattr(s, f.name) for f in fields(Summary) if f.name != "stats"}
    return Summary(**d, stats=_stats(st))


# -- results --------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class Trajectory:
    """Time history sampled from the dense output.

    Attributes
    ----------
    t : ndarray
        Times [s].
    x : ndarray
        Absolute displacement of the mass x = u + z [m]: z exact for a harmonic base,
        band-limited (no drift) for a :func:`qzsfric.white_noise` record, and for
        :func:`sampled_base` samples the double integral from a base at rest at t = 0 (see
        :class:`SampledBase`).
    u : ndarray
        Relative displacement u = x - z [m].
    v : ndarray
        Relative velocity u' [m/s].
    w : ndarray
        Slip of the friction contact (slider position) [m]; its net change is the payload's
        drift (negative = sinking).
    force : ndarray
        Element force F [N] (static_load - slip_force <= F <= static_load + slip_force).
    acc : ndarray
        Absolute acceleration of the mass -(c u' + F + payload_mismatch)/m [m/s^2].
    slipping : ndarray of bool
        Contact slipping at the sample.
    stats : dict
        accepted, rejected, rhs_evals, stick_to_slip, slip_to_stick, kept (located events after
        which the mode was kept: grazing), events (their sum; it includes the mode decided at
        t = 0 for a start on a slip threshold, which ``events`` below does not list, having
        located nothing), breaks (steps ended on excitation samples),
        slip_time [s], high_order (accepted DOP853 steps, included in accepted), handed (DOP853
        steps redone by Dormand-Prince 5(4) because they might hold an event).
    events : dict
        With ``log_events=True``: arrays t, u, v, from_mode, to_mode (0 stick, +1/-1 slip) of
        every located event; empty arrays otherwise.
    """

    t: _F
    x: _F
    u: _F
    v: _F
    w: _F
    force: _F
    acc: _F
    slipping: NDArray[np.bool_]
    stats: dict[str, Any] = field(default_factory=dict)
    events: dict[str, Any] = field(default_factory=dict)

    def friction_force(self) -> tuple[_F, _F]:
        """(t [s], F [N]): the friction-force history (paper Fig 6)."""
        return self.t, self.force


@dataclass(frozen=True)
class Summary:
    """Running statistics of a run without stored history (``simulate(..., summary=True)``).

    Means and RMS over the samples at ``fs_out`` in [t_stat, t_end], ``slip_fraction`` the time
    spent slipping in [t_stat, t_end] over its length; ``x1``/``u1`` first-harmonic
    amplitudes [m] over the last ``harmonic_cycles`` periods (harmonic input; NaN otherwise), by
    Gauss quadrature on the dense output; energies [J] over the whole run: ``work_in`` =
    int -m z'' u' dt, ``dissipated_viscous`` = int c u'^2 dt, ``dissipated_friction`` =
    int (F - static_load) w' dt = slip_force times the slip travel, ``energy_start``/
    ``energy_end`` = m u'^2/2 + G(u - w), G the spring energy.
    ``max_abs_x`` under a sampled base (a :func:`qzsfric.white_noise` record too) takes the base
    at rest at t = 0 (see :class:`SampledBase`) and carries its drift; a :class:`Trajectory` of a
    white-noise record has the band-limited ``x``.

    The slider: ``drift`` = w(last sample) - w(first sample) of the statistics window [m] (the
    payload's net sinking when negative), ``drift_time`` the time between those samples [s]
    (``sink_rate`` = drift / drift_time [m/s]), ``mean_x`` the mean payload position x = u + z
    [m]. ``static_work`` = static_load (w_end - w_start) + payload_mismatch (u_end - u_start)
    over the whole run [J]: minus the potential energy the payload lost, so that
    work_in = dissipation + change of stored energy + static_work.
    """

    n: int
    mean_acc: float
    rms_acc: float
    mean_u: float
    rms_u: float
    max_abs_x: float
    max_abs_u: float
    max_abs_force: float
    x1: float
    u1: float
    slip_fraction: float
    work_in: float
    dissipated_viscous: float
    dissipated_friction: float
    energy_start: float
    energy_end: float
    drift: float = 0.0
    drift_time: float = 0.0
    mean_x: float = math.nan
    static_work: float = 0.0
    stats: dict[str, Any] = field(default_factory=dict)

    @property
    def sink_rate(self) -> float:
        """drift / drift_time [m/s] (negative = sinking; NaN for a window of one sample)."""
        return self.drift / self.drift_time if self.drift_time > 0 else math.nan

    @property
    def energy_residual(self) -> float:
        """work_in - (dissipation + change of stored energy + static_work) [J]; ~0 up to the
        tolerance."""
        return self.work_in - (
            self.dissipated_viscous
            + self.dissipated_friction
            + self.energy_end
            - self.energy_start
            + self.static_work
        )


class Runs(list):  # type: ignore[type-arg]
    """The results of :func:`simulate_many` (a list, in input order) with the slider's
    statistics over the runs.

    ``sink_rate`` [m/s] per run: for summaries ``Summary.sink_rate`` (net slip over the
    statistics window / its duration), for trajectories (w[-1] - w[0]) / (t[-1] - t[0]).
    ``sink_rate_mean``, ``sink_rate_std`` [m/s]: mean and sample standard deviation over runs.
    ``wander_std`` [m]: spread (sample std over runs) of the slider's net slip at the end
    (trajectories: w[-1] - w[0]; summaries: the drift over the window). NaN below two runs.
    """

    @property
    def sink_rate(self) -> _F:
        out = []
        for r in self:
            if isinstance(r, Summary):
                out.append(r.sink_rate)
            else:
                dt = float(r.t[-1] - r.t[0]) if len(r.t) > 1 else 0.0
                out.append(float(r.w[-1] - r.w[0]) / dt if dt > 0 else math.nan)
        return np.asarray(out, dtype=np.float64)

    @property
    def sink_rate_mean(self) -> float:
        return float(np.mean(self.sink_rate)) if len(self) else math.nan

    @property
    def sink_rate_std(self) -> float:
        return float(np.std(self.sink_rate, ddof=1)) if len(self) > 1 else math.nan

    @property
    def wander_std(self) -> float:
        if len(self) < 2:
            return math.nan
        d = [r.drift if isinstance(r, Summary) else float(r.w[-1] - r.w[0]) for r in self]
        return float(np.std(d, ddof=1))


def simulate(
    iso: Isolator,
    exc: HarmonicBase | SampledBase,
    t_end: float,
    fs_out: float | None = None,
    rtol: float = 1e-8,
    atol: float = 1e-12,
    *,
    max_step: float = math.inf,
    max_steps: int = 2_000_000_000,
    initial: tuple[float, float, float] | None = None,
    summary: bool = False,
    t_stat: float = 0.0,
    harmonic_cycles: float = 10.0,
    method: str = "auto",
    log_events: bool = False,
) -> Trajectory | Summary:
    """Integrates the isolator from rest (stuck, no slip offset) to ``t_end``.

    Parameters
    ----------
    iso : Isolator
    exc : HarmonicBase or SampledBase
        From :func:`harmonic_base` or :func:`sampled_base` (or a :func:`white_noise` record).
    t_end : float
        End time [s], 0 < t_end (<= the last sample time of a sampled base).
    fs_out : float, optional
        Output sample rate [Hz]. None: the excitation's sample rate (sampled base) or 64 points
        per period (harmonic base). Samples at t = j / fs_out in [0, t_end]; when t_end is a
        sample time to within rounding (e.g. t_end = n T and fs_out = 64 / T) the last sample
        is at t_end exactly.
    rtol, atol : float
        Local error tolerances of each step (atol in m and m/s).
    max_step : float
        Largest step [s].
    max_steps : int
        Bound on the number of attempted steps (SolverError beyond).
    initial : (u0 [m], v0 [m/s], w0 [m]), optional
        Initial relative displacement, velocity and slip (default at rest, zero); the spring
        force must lie in the stuck band, static_load - slip_force <= g(u0 - w0) <=
        static_load + slip_force (|g(u0 - w0)| <= slip_force without a static load), else a
        ValueError. With static_load >= slip_force (the payload slides, as from rest) a start
        beyond the band is moved onto its nearer edge by shifting w0.
    summary : bool
        Return a :class:`Summary` of running statistics instead of a :class:`Trajectory`
        (no history stored: use for long runs).
    t_stat : float
        Summary only: start of the statistics window [s].
    harmonic_cycles : float
        Summary only: number of final periods for the first harmonic.
    method : {"auto", "dopri5", "dop853"}
        Runge-Kutta pair. "dop853" (Hairer's 8(5,3)) takes the smooth stretches, about a
        quarter of the steps of "dopri5" at rtol 1e-8; a step that may hold a stick/slip event
        is done again by Dormand-Prince 5(4), whose event location is exhaustive. "auto"
        (default): dop853 for a harmonic base, dopri5 for a sampled one (its steps end on every
        sample, where the first-order hold has kinks).
    log_events : bool
        Keep every located event in ``Trajectory.events``.

    Returns
    -------
    Trajectory or Summary

    Raises
    ------
    ValueError
        An argument out of range (the message names it and the allowed range).
    qzsfric.SolverError
        Step-size underflow, max_steps reached, or a Zeno-like cascade of events.
    """
    iso = _check_iso(iso)
    noise, exc = exc, _check_exc(_as_base(exc))
    te = _positive("t_end", t_end, "s")
    _check_t_end(exc, te)
    run = _run_args(te, fs_out, rtol, atol, max_step, max_steps, initial, method)
    if summary:
        ts, hc = _summary_args(t_stat, harmonic_cycles, te)
        s, st = _core.simulate_summary(iso, exc, replace(run, t_stat=ts, harmonic_cycles=hc))
        return _summary(s, st)
    tr, st, ev = _core.simulate(iso, exc, replace(run, log_events=bool(log_events)))
    return _trajectory(noise, tr, st, ev)


def _check_t_end(exc: object, te: float, name: str = "t_end") -> None:
    if isinstance(exc, SampledBase) and te > exc.duration * (1 + 1e-12):
        raise ValueError(
            f"{name} = {te!r} is invalid: allowed range is 0 < t_end <= {exc.duration!r} "
            "(the last sample of the excitation) [s]"
        )


def _run_args(
    te: float,
    fs_out: Any,
    rtol: Any,
    atol: Any,
    max_step: Any,
    max_steps: Any,
    initial: Any,
    method: Any,
) -> _Run:
    fo = None if fs_out is None else _positive("fs_out", fs_out, "Hz")
    r, a, h = _tolerances(rtol, atol, max_step)
    ms = _int("max_steps", max_steps, 1, 2**62)
    if initial is None:
        return _Run(te, fo, (0.0, 0.0, 0.0), _Ode(r, a, h, ms, method))
    if len(initial) != 3:
        raise ValueError(f"initial = {initial!r} is invalid: allowed is a tuple (u0, v0, w0)")
    u0, v0, w0 = (_real(n, x) for n, x in zip(("u0", "v0", "w0"), initial, strict=True))
    for n, x in zip(("u0", "v0", "w0"), (u0, v0, w0), strict=True):
        if not math.isfinite(x):
            raise ValueError(f"{n} = {x!r} is invalid: allowed range is finite values")
    return _Run(te, fo, (u0, v0, w0), _Ode(r, a, h, ms, method))


def _summary_args(t_stat: Any, harmonic_cycles: Any, te: float) -> tuple[float, float]:
    ts = _real("t_stat", t_stat)
    if not (0.0 <= ts <= te):
        raise ValueError(f"t_stat = {ts!r} is invalid: allowed range is 0 <= t_stat <= t_end")
    return ts, _positive("harmonic_cycles", harmonic_cycles, "-")


def simulate_many(
    iso: Isolator,
    excs: Sequence[HarmonicBase | SampledBase],
    t_end: float,
    fs_out: float | None = None,
    rtol: float = 1e-8,
    atol: float = 1e-12,
    *,
    max_step: float = math.inf,
    max_steps: int = 2_000_000_000,
    initial: tuple[float, float, float] | None = None,
    summary: bool = False,
    t_stat: float = 0.0,
    harmonic_cycles: float = 10.0,
    threads: int | None = None,
    lanes: int = 4,
    method: str = "auto",
) -> list[Trajectory] | list[Summary]:
    """:func:`simulate` for many excitations of one isolator at once, interleaved.

    Each thread keeps ``lanes`` runs in flight and computes their Dormand-Prince steps
    together: one run's stages are a chain of dependent square roots and divisions, and
    independent runs fill the latency (about 2x the throughput of one run at a time for
    sampled excitations). Every run takes exactly the steps it takes alone, so each result is
    bit-for-bit that of ``simulate(iso, excs[i], t_end, ...)``, whatever ``lanes`` and
    ``threads`` are. The runs share ``t_end`` and the options; event logging is not available
    here (use :func:`simulate`).

    Parameters
    ----------
    iso : Isolator
    excs : sequence of HarmonicBase, SampledBase or white_noise records
        One excitation per run (at least one); sampled ones must reach ``t_end``.
    t_end, fs_out, rtol, atol, max_step, max_steps, initial, summary, t_stat, harmonic_cycles :
        As for :func:`simulate` (``fs_out=None``: each excitation's own default).
    threads : int, optional
        Threads (default: all cores).
    lanes : int
        Runs interleaved per thread at most: 1, 2, 4 (default) or 8 (sampled bases; runs that
        take DOP853 steps, harmonic bases with ``method="auto"``, go one at a time per thread).
        With fewer runs than ``threads * lanes`` each thread takes ceil(runs / threads), so
        that every thread has work. Results are bit-for-bit the same for any value.
    method : str
        As for :func:`simulate`.

    Returns
    -------
    list of Trajectory, or of Summary with ``summary=True``, in the order of ``excs``.

    Raises
    ------
    ValueError, TypeError
        A bad argument (named, with its allowed range; ``excs[i]`` for an excitation).
    qzsfric.SolverError
        A run failed (the message names the run).
    KeyboardInterrupt
        Ctrl-C: all runs stop within about 0.25 s.
    """
    iso = _check_iso(iso)
    try:
        items = list(excs)
    except TypeError as exc:
        raise TypeError(
            f"excs must be a sequence of excitations, got {type(excs).__name__}"
        ) from exc
    if not items:
        raise ValueError("excs = [] is invalid: allowed is at least one excitation")
    te = _positive("t_end", t_end, "s")
    bases = []
    for i, e in enumerate(items):
        try:
            e = _check_exc(_as_base(e))
        except TypeError as exc:
            raise TypeError(f"excs[{i}]: {exc}") from None
        _check_t_end(e, te, f"t_end (for excs[{i}])")
        bases.append(e)
    run = _run_args(te, fs_out, rtol, atol, max_step, max_steps, initial, method)
    if summary:
        ts, hc = _summary_args(t_stat, harmonic_cycles, te)
        run = replace(run, t_stat=ts, harmonic_cycles=hc)
    if threads is None:
        th = 0
    else:
        th = _int("threads", threads, 1, 4096)
    if isinstance(lanes, bool) or lanes not in (1, 2, 4, 8):
        raise ValueError(f"lanes = {lanes!r} is invalid: allowed values are 1, 2, 4 or 8")
    out = _core.simulate_many(iso, bases, run, bool(summary), _Parallel(th, int(lanes)))
    if summary:
        return Runs(_summary(d, st) for d, st in out)
    return Runs(_trajectory(e, d, st) for e, (d, st) in zip(items, out, strict=True))


# -- stepped sine ---------------------------------------------------------------------------
def paper_omegas(w_min: float = 3.0, w_max: float = 50.0, step: float = 0.1) -> _F:
    """The paper's protocol (section 3): omega from w_min up to w_max and back down in steps of
    ``step`` [rad/s] (w_max once). Default 3 -> 50 -> 3 rad/s in 0.1 rad/s: 941 steps."""
    lo = _positive("w_min", w_min, "rad/s")
    hi = _positive("w_max", w_max, "rad/s")
    st = _positive("step", step, "rad/s")
    if hi <= lo:
        raise ValueError(f"w_max = {hi!r} is invalid: allowed range is w_max > w_min = {lo!r}")
    n = int(math.floor((hi - lo) / st + 1e-9))  # never beyond w_max
    up = lo + st * np.arange(n + 1)
    return np.concatenate([up, up[-2::-1]])


@dataclass(frozen=True, eq=False)
class Sweep:
    """Stepped-sine results, one entry per frequency step (in sweep order).

    Attributes
    ----------
    omega : ndarray
        Excitation frequency [rad/s].
    X_max : ndarray
        max |x| over the recorded cycles [m] (the paper's measure; includes the slider's
        permanent offset after a jump; compare T_abs).
    T_abs, T_rel : ndarray
        First-harmonic amplitudes |X1|/Z and |U1|/Z [-] (free of the offset).
    T_abs_pp : ndarray
        Half peak-to-peak of x over Z [-].
    X1, U1, X_half_pp, x_mean : ndarray
        The same in metres, and the mean of x (the offset) [m].
    slipped : ndarray of bool
        The contact slipped during the recorded cycles.
    drift_per_cycle : ndarray
        Net slip of the slider per cycle over the (last) record cycles [m/cycle]: the payload's
        drift per cycle when it ratchets (negative = sinking; 0 while stuck).
    cycles, events : ndarray
        Cycles integrated and stick/slip events per step.
    Z : float
        Base amplitude [m].
    stats : dict
        Integrator counts over the whole sweep.
    history : dict or None
        With ``history_per_cycle > 0``: arrays t, omega, u, x, w, force over the whole sweep.
    """

    omega: _F
    X_max: _F
    T_abs: _F
    T_rel: _F
    T_abs_pp: _F
    X1: _F
    U1: _F
    X_half_pp: _F
    x_mean: _F
    slipped: NDArray[np.bool_]
    cycles: _F
    events: _F
    Z: float
    stats: dict[str, Any] = field(default_factory=dict)
    history: dict[str, _F] | None = None
    drift_per_cycle: _F = field(default_factory=lambda: np.zeros(0))

    def to_dataframe(self) -> Any:
        """pandas DataFrame of the per-step fields."""
        import pandas as pd

        return pd.DataFrame(
            {
                k: getattr(self, k)
                for k in (
                    "omega",
                    "X_max",
                    "T_abs",
                    "T_rel",
                    "T_abs_pp",
                    "x_mean",
                    "slipped",
                    "cycles",
                    "events",
                )
            }
        )


def stepped_sine(
    iso: Isolator,
    Z: float,
    omegas: ArrayLike | None = None,
    settle_cycles: int = 10,
    record_cycles: int = 5,
    *,
    until_converged: bool = False,
    conv_tol: float = 1e-4,
    max_cycles: int = 2000,
    samples_per_cycle: int = 64,
    history_per_cycle: int = 0,
    rtol: float = 1e-8,
    atol: float = 1e-12,
    max_step: float = math.inf,
    max_steps: int = 2_000_000_000,
    method: str = "auto",
) -> Sweep:
    """Stepped-sine sweep following the paper (section 3).

    Starts at rest; each frequency step lasts whole forcing cycles and starts where the last
    ended (state carried over). The base displacement is phase-continuous (every step starts at
    base phase 0); the base velocity jumps by Z (omega_k - omega_{k-1}), and the mass keeps its
    absolute velocity. Default 10 + 5 = 15 cycles per step, as the paper.

    Parameters
    ----------
    iso : Isolator
    Z : float
        Base amplitude [m] (the paper uses Zhat = Z/a = 0.035 and 0.055).
    omegas : array, optional
        Frequencies [rad/s] in sweep order; default :func:`paper_omegas` (3 -> 50 -> 3 rad/s).
    settle_cycles : int
        Cycles per step before recording (>= 0).
    record_cycles : int
        Cycles recorded per step (>= 1): X_max, the first harmonic and the half peak-to-peak are
        taken over these.
    until_converged : bool
        Repeat the recording window until the first harmonic |X1| changes by less than
        ``conv_tol`` (relative) between windows, up to ``max_cycles`` cycles per step.
    samples_per_cycle : int
        Samples per cycle for X_max and the half peak-to-peak (parabolic peak refinement).
    history_per_cycle : int
        Keep a time history (t, omega, u, x, w, force) at this many points per cycle (0: none).
    rtol, atol, max_step, max_steps, method
        Integrator settings as in :func:`simulate` (``method="auto"``: DOP853 away from the
        stick/slip events, Dormand-Prince 5(4) at them).

    Returns
    -------
    Sweep
    """
    iso = _check_iso(iso)
    z = _positive("Z", Z, "m")
    if omegas is None:
        om = paper_omegas()
    else:
        om = np.ascontiguousarray(np.atleast_1d(np.asarray(omegas, dtype=np.float64)))
        if om.ndim != 1 or om.size == 0:
            raise ValueError(f"omegas must be a non-empty 1-D array, got shape {om.shape}")
        bad = ~(np.isfinite(om) & (om > 0))
        if bad.any():
            i = int(np.argmax(bad))
            raise ValueError(
                f"omegas[{i}] = {om[i]!r} is invalid: allowed range is 0 < omega < inf [rad/s]"
            )
    sc = _int("settle_cycles", settle_cycles, 0, 10**7)
    rc = _int("record_cycles", record_cycles, 1, 10**7)
    mc = _int("max_cycles", max_cycles, 1, 10**9)
    spc = _int("samples_per_cycle", samples_per_cycle, 8, 10**6)
    hpc = _int("history_per_cycle", history_per_cycle, 0, 10**6)
    ct = _positive("conv_tol", conv_tol, "-")
    r, a, h = _tolerances(rtol, atol, max_step)
    ms = _int("max_steps", max_steps, 1, 2**62)
    sweep = _Sweep(sc, rc, spc, bool(until_converged), ct, mc, hpc, _Ode(r, a, h, ms, method))
    d, st, hist = _core.stepped_sine(iso, z, om, sweep)
    return Sweep(
        omega=d.omega,
        X_max=d.x_max,
        T_abs=d.x1 / z,
        T_rel=d.u1 / z,
        T_abs_pp=d.x_half_pp / z,
        X1=d.x1,
        U1=d.u1,
        X_half_pp=d.x_half_pp,
        x_mean=d.x_mean,
        slipped=d.slipped,
        cycles=d.cycles,
        events=d.events,
        Z=z,
        stats=_stats(st),
        history={k: getattr(hist, k) for k in _HISTORY_FIELDS} if hpc > 0 else None,
        drift_per_cycle=d.drift_per_cycle,
    )


def friction_force_history(
    iso: Isolator,
    Z: float,
    omegas: ArrayLike | None = None,
    points_per_cycle: int = 32,
    **kwargs: Any,
) -> tuple[_F, _F, _F]:
    """Friction-force history over a stepped-sine sweep (paper Fig 6: omega 3 -> 50 rad/s).

    Returns (t [s], F [N], omega [rad/s]) sampled at ``points_per_cycle`` per cycle. Keyword
    arguments go to :func:`stepped_sine`. The paper's figure uses the upward sweep only:
    ``omegas=np.arange(30, 501) / 10``.
    """
    ppc = _int("points_per_cycle", points_per_cycle, 1, 10**6)
    sw = stepped_sine(iso, Z, omegas, history_per_cycle=ppc, **kwargs)
    assert sw.history is not None
    return sw.history["t"], sw.history["force"], sw.history["omega"]


def steady_hysteresis_loop(
    iso: Isolator,
    Z: float,
    omega: float,
    cycles: int = 200,
    n: int = 256,
    rtol: float = 1e-10,
    atol: float = 1e-14,
) -> tuple[_F, _F]:
    """Steady hysteresis loop u -> F under harmonic base motion (paper Fig 7).

    Integrates ``cycles`` periods from rest and returns the last period sampled at ``n``
    points per period, both ends included (``n + 1`` points, so the loop closes):
    (u [m], F [N]). With friction the settled loop carries the slider's offset in u.
    """
    exc = harmonic_base(Z, omega)
    nc = _int("cycles", cycles, 1, 10**7)
    npts = _int("n", n, 4, 10**6)
    T = exc.period
    tr = simulate(iso, exc, nc * T, fs_out=npts / T, rtol=rtol, atol=atol)
    assert isinstance(tr, Trajectory)
    # The record holds nc * npts + 1 samples, the last at t_end (see simulate): the last
    # period is samples (nc - 1) npts .. nc npts.
    if tr.t.size != nc * npts + 1:
        raise RuntimeError(f"expected {nc * npts + 1} samples over {nc} periods, got {tr.t.size}")
    j0 = (nc - 1) * npts
    return tr.u[j0:], tr.force[j0:]
