"""``qzsfric reproduce``: every figure of the paper that has data, with its data (CSV), the
parameters used (JSON) and a summary table of the paper's stated numbers against ours.

The paper leaves several values unstated (see the README's Errata); the choices made here
(``CHOICES``) are written into the ``parameters.json`` next to each figure and listed in
``summary.md``.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from . import _reproduce_deadweight
from ._frf import FRF, STYLE, frf
from .element import hysteresis_loop
from .isolator import Isolator
from .montecarlo import monte_carlo
from .random import G0, g2_per_hz, psd, white_noise
from .timedomain import paper_omegas, stepped_sine

__all__ = ["reproduce"]

PAPER = Isolator.paper()

#: Values the paper leaves unstated (see the README's Errata), as chosen here.
CHOICES = [
    "Fig 9: low levels Zhat = 0.015, 0.025, 0.035; high levels 0.045, 0.055, 0.065 (the text "
    "names 0.035, 0.045, 0.055 and 0.065).",
    'Fig 10: damping ratios of the QZS isolator 0.01, 0.02, 0.03, 0.04, 0.05 ("0.01 to 0.05"); '
    "the friction isolator has zeta = 0 (as the paper says).",
    "Figs 11-12: viscous damping ratios 0, 0.005, 0.01, 0.015, 0.03.",
    "Fig 13: slip forces 5, 10, 15, 20, 30 N and the frictionless QZS isolator (only 5 N is "
    "named).",
    "Figs 5-7: the paper's sweep 3 -> 50 -> 3 rad/s in 0.1 rad/s steps, 15 cycles per step "
    "(0.5 rad/s with --quick); the time-domain measure plotted is the first harmonic |X1|/Z "
    "(max|x|/Z, which carries the slider's offset after a jump, see the README's Errata, is in "
    "the CSV).",
    "Figs 14-15: white noise 1-500 Hz, S0 = 0.1 g^2/Hz, fs = 5 kHz, 100 s per run (20 s with "
    "--quick), first 2 s of each run discarded, Welch with 4096-sample Hann segments (1.22 Hz), "
    "16 seeds (4 with --quick).",
]
OMEGA_WINDOW = (0.02, 0.40)  # Omega range of the FRF figures


class _Run:
    """Output directory, progress lines, the settings every figure shares, the results one
    figure passes to the next (``state``), parameters and the summary rows."""

    def __init__(self, out: Path, quick: bool, progress: bool, total: int):
        self.out = out
        self.quick = quick
        self.iso = PAPER
        self.sweep_step = 0.5 if quick else 0.1  # rad/s, Figs 5-7
        self.S0 = g2_per_hz(0.1)  # Figs 14-15
        self.n_runs, self.duration = (4, 20.0) if quick else (16, 100.0)
        #: results one figure hands to a later one or to the summary rows
        self.state: dict[str, Any] = {}
        self.progress = progress
        self.total = total
        self.k = 0
        self.rows: list[dict[str, Any]] = []
        self.params: dict[str, Any] = {}
        self.t0 = time.perf_counter()

    def step(self, name: str, fn: Callable[[], None]) -> None:
        self.k += 1
        t = time.perf_counter()
        if self.progress:
            print(f"[{self.k:2d}/{self.total}] {name} ...", end="", flush=True)
        fn()
        if self.progress:
            print(f" {time.perf_counter() - t:6.1f} s", flush=True)

    def save(self, fig: Any, stem: str, params: dict[str, Any]) -> None:
        fig.savefig(self.out / f"{stem}.png", dpi=110)
        import matplotlib.pyplot as plt

        plt.close(fig)
        self.params[stem] = params
        (self.out / f"{stem}.parameters.json").write_text(
            json.dumps(params, indent=2, default=_json) + "\n"
        )

    def csv(self, stem: str, columns: dict[str, Any]) -> None:
        import pandas as pd

        pd.DataFrame({k: pd.Series(np.asarray(v)) for k, v in columns.items()}).to_csv(
            self.out / f"{stem}.csv", index=False
        )

    def row(self, quantity: str, paper: str, ours: str, note: str) -> None:
        self.rows.append({"quantity": quantity, "paper": paper, "qzsfric": ours, "note": note})


def _json(o: Any) -> Any:
    if isinstance(o, float) and not math.isfinite(o):
        return str(o)
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    return str(o)


def _iso_dict(iso: Isolator) -> dict[str, float]:
    return {k: getattr(iso, k) for k in ("m", "kv", "kh", "a", "L0", "slip_force", "zeta")}


def _fig(ncols: int = 1, w: float = 6.4, h: float = 4.4) -> tuple[Any, Any]:
    import matplotlib.pyplot as plt

    return plt.subplots(1, ncols, figsize=(w * ncols, h), constrained_layout=True)


def _frf(iso: Isolator, zhat: float, window: tuple[float, float] = OMEGA_WINDOW) -> FRF:
    wn = iso.omega_n
    return frf(iso, zhat * iso.a, omega=(window[0] * wn, window[1] * wn), warn=False)


def _plot_frf(
    ax: Any,
    r: FRF,
    label: str,
    color: str,
    kind: str = "abs",
    alpha: float = 1.0,
    lw: float | None = None,
    unstable_label: str | None = None,
) -> None:
    """A branch in the line styles of ``FRF.plot`` (``_frf.STYLE``: stable parts solid,
    unstable parts dashed and a little thinner) in the branch's own colour (a figure holds
    several branches), with circles at unstable points (the paper's 'circle' marks the unstable
    range), in the legend as ``unstable_label``. ``lw``: the stable line width (default
    STYLE's)."""
    stable = {**STYLE["stable"], "color": color, "alpha": alpha}
    unstable = {**STYLE["unstable"], "color": color, "alpha": alpha}
    if lw is not None:
        unstable["lw"] = lw * STYLE["unstable"]["lw"] / STYLE["stable"]["lw"]
        stable["lw"] = lw
    x = r.Omega
    y = r.T_abs if kind == "abs" else r.T_rel
    m = r.in_window
    st = r.stable | r.marginal
    ys = np.where(st, y, np.nan)
    yu = np.where(~st, y, np.nan)
    ax.plot(x[m], ys[m], label=label, **stable)
    if np.any(~st & m):
        idx = np.flatnonzero(~st & m)
        ax.plot(x[m], yu[m], **unstable)
        ax.plot(
            x[idx[:: max(1, len(idx) // 12)]],
            y[idx[:: max(1, len(idx) // 12)]],
            "o",
            mfc="none",
            color=color,
            ms=5,
            alpha=alpha,
        )
        if unstable_label:  # legend proxy: the dashed line with its circles
            ax.plot([], [], marker="o", mfc="none", ms=5, label=unstable_label, **unstable)


def _frf_columns(prefix: str, r: FRF) -> dict[str, Any]:
    return {
        f"{prefix}_Omega": r.Omega,
        f"{prefix}_T_abs": r.T_abs,
        f"{prefix}_T_rel": r.T_rel,
        f"{prefix}_stable": r.stable,
        f"{prefix}_stuck": r.stuck,
    }


def _ranges(r: FRF) -> list[tuple[float, float]]:
    wn = r.iso.omega_n
    return [(min(a, b) / wn, max(a, b) / wn) for a, b in r.slip_ranges]


def _fmt_ranges(rs: list[tuple[float, float]]) -> str:
    return ", ".join(f"[{a:.3f}, {b:.3f}]" for a, b in rs) if rs else "none"


def reproduce(out: str | Path, quick: bool = False, progress: bool = True) -> dict[str, Any]:
    """Regenerate the paper's figures, their data and a summary into ``out``.

    Parameters
    ----------
    out : path
        Output directory (created).
    quick : bool
        Coarser sweeps (0.5 rad/s steps), fewer and shorter random runs, coarser grids in the
        deadweight section: a first look in about 15 s (the full run: about 30 s). The FRFs
        are computed in full either way (they take milliseconds).
    progress : bool
        Print one line per figure.

    Returns
    -------
    dict with the summary rows and the output directory.
    """
    import matplotlib

    matplotlib.use("Agg")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    R = _Run(out, quick, progress, total=13)
    R.step("Fig 3  hysteresis loops of the element", lambda: _fig3(R))
    R.step("Fig 5a HBM vs time integration, Zhat = 0.035", lambda: _fig5(R, 0.035, "a"))
    R.step("Fig 5b HBM vs time integration, Zhat = 0.055", lambda: _fig5(R, 0.055, "b"))
    _rows_fig5(R)
    R.step("Fig 6  friction-force history over the sweep", lambda: _fig6(R))
    _rows_fig6(R)
    R.step("Fig 7  hysteresis loop at Omega = 0.155", lambda: _fig7(R))
    R.step(
        "Fig 9a friction vs QZS vs linear, low levels", lambda: _fig9(R, [0.015, 0.025, 0.035], "a")
    )
    R.step(
        "Fig 9b friction vs QZS vs linear, high levels",
        lambda: _fig9(R, [0.045, 0.055, 0.065], "b"),
    )
    _rows_fig9(R)
    R.step("Fig 10 QZS damping ratios vs friction without viscous damping", lambda: _fig10(R))
    R.step("Figs 11-12 viscous damping, absolute and relative", lambda: _fig11_12(R))
    R.step("Fig 13 slip force", lambda: _fig13(R))
    _rows_fig13(R)
    R.step("Fig 14 random base acceleration and its PSD", lambda: _fig14(R))
    _rows_fig14(R)
    R.step(
        f"Fig 15 response PSDs ({R.n_runs} runs x {R.duration:g} s x 4 isolators)",
        lambda: _fig15(R),
    )
    _rows_fig15(R)
    _reproduce_deadweight.deadweight_section(R, PAPER, R.quick)
    return _write_summary(R)


def _fig3(R: _Run) -> None:
    """Fig 3: hysteresis loops of the element at four amplitudes."""
    iso = R.iso
    d = iso.slip_deflection
    amps = [0.8 * d, 1.5 * d, 3 * d, 6 * d]
    fig, ax = _fig()
    cols: dict[str, Any] = {}
    for U in amps:
        u, F = hysteresis_loop(iso, U, 721)
        ax.plot(1e3 * u, F, label=f"U = {U / d:.1f} d = {1e3 * U:.1f} mm")
        cols[f"u_m@U={U:.6g}"] = u
        cols[f"F_N@U={U:.6g}"] = F
    ax.set_xlabel("relative displacement u [mm]")
    ax.set_ylabel("friction force F [N]")
    ax.set_title(
        f"Fig 3: QZS dry-friction element, slip force {iso.slip_force:g} N, d = {1e3 * d:.2f} mm"
    )
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    R.csv("fig03_hysteresis_loops", cols)
    R.save(
        fig,
        "fig03_hysteresis_loops",
        {"isolator": _iso_dict(iso), "U_m": amps, "slip_deflection_m": d},
    )


def _fig5(R: _Run, zhat: float, letter: str) -> None:
    """Fig 5a/b: the HBM branch against the stepped-sine sweep at Zhat = ``zhat``."""
    iso, wn, state, sweep_step = R.iso, R.iso.omega_n, R.state, R.sweep_step
    Z = zhat * iso.a
    r = _frf(iso, zhat)
    oms = paper_omegas(3.0, 50.0, sweep_step)
    sw = stepped_sine(iso, Z, oms, history_per_cycle=32 if zhat == 0.055 else 0)
    state[f"sweep{zhat}"] = sw
    state[f"frf{zhat}"] = r
    n_up = int(np.argmax(oms)) + 1
    fig, ax = _fig()
    _plot_frf(
        ax,
        r,
        "HBM (1 harmonic), stable",
        "C0",
        unstable_label="HBM unstable (dashed, circles)",
    )
    ax.plot(
        sw.omega[:n_up] / wn,
        sw.T_abs[:n_up],
        "^",
        mfc="none",
        color="C2",
        ms=4,
        label="time integration, increasing omega",
    )
    ax.plot(
        sw.omega[n_up:] / wn,
        sw.T_abs[n_up:],
        "x",
        color="C3",
        ms=4,
        label="time integration, decreasing omega",
    )
    for k, (a, b) in enumerate(_ranges(r)):
        ax.axvspan(a, b, label="stick-slip (HBM)" if k == 0 else None, **STYLE["stick_slip"])
    ax.set_xlim(*OMEGA_WINDOW)
    ax.set_xlabel(r"$\Omega = \omega/\omega_n$")
    ax.set_ylabel("absolute transmissibility X1/Z (first harmonic)")
    ax.set_title(f"Fig 5{letter}: Zhat = {zhat}, slip force 10 N, zeta 0.015")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    R.csv(
        f"fig05{letter}_hbm_vs_time_integration",
        {
            **_frf_columns("hbm", r),
            "sweep_direction": np.where(np.arange(len(sw.omega)) < n_up, "up", "down"),
            "sweep_omega_rad_s": sw.omega,
            "sweep_Omega": sw.omega / wn,
            "sweep_T_abs_first_harmonic": sw.T_abs,
            "sweep_T_abs_max_abs_x": sw.X_max / Z,
            "sweep_T_abs_half_pp": sw.T_abs_pp,
            "sweep_slipped": sw.slipped,
        },
    )
    R.save(
        fig,
        f"fig05{letter}_hbm_vs_time_integration",
        {
            "isolator": _iso_dict(iso),
            "Zhat": zhat,
            "Z_m": Z,
            "sweep_rad_s": [3.0, 50.0, sweep_step],
            "cycles_per_step": "10 settle + 5 record (15, as the paper)",
            "time_measure": "first harmonic |X1|/Z (max|x| carries the slider offset, "
            "see the README's Errata); "
            "max|x|/Z in the CSV",
        },
    )
    slip_sw = sw.omega[sw.slipped] / wn
    sw_range = (float(slip_sw.min()), float(slip_sw.max())) if slip_sw.size else None
    state[f"sweep_range{zhat}"] = sw_range


def _rows_fig5(R: _Run) -> None:
    """Summary rows of Fig 5: the stick-slip ranges (sec 3) and one harmonic against seven."""
    iso, wn, state, sweep_step = R.iso, R.iso.omega_n, R.state, R.sweep_step
    paper_ranges_sec3 = {0.035: (0.161, 0.164), 0.055: (0.145, 0.183)}
    for zhat, (pa, pb) in paper_ranges_sec3.items():
        ours = _ranges(state[f"frf{zhat}"])
        swr = state[f"sweep_range{zhat}"]
        R.row(
            f"stick-slip Omega range, upper branch, Zhat = {zhat} (sec 3)",
            f"[{pa}, {pb}]",
            f"HBM {_fmt_ranges(ours)}; sweep {_fmt_ranges([swr]) if swr else 'none'}",
            "HBM ends are located to 1e-8; the paper read its range off plots; the sweep "
            f"resolves {sweep_step:g} rad/s = {sweep_step / wn:.4f} in Omega and slips a little "
            "earlier on the way up, from the transient after each step",
        )

    # one harmonic against seven (the paper: "minor deviations around the resonance region")
    r1 = state["frf0.055"]
    r7 = frf(
        iso,
        0.055 * iso.a,
        omega=(OMEGA_WINDOW[0] * wn, OMEGA_WINDOW[1] * wn),
        harmonics=7,
        warn=False,
    )
    jd1 = r1.jump_down[0] / wn if r1.jump_down else math.nan
    jd7 = r7.jump_down[0] / wn if r7.jump_down else math.nan
    p1, p7 = r1.peak("abs"), r7.peak("abs")
    R.row(
        "one harmonic is sufficient (sec 3), Zhat = 0.055",
        "minor deviations around resonance",
        f"jump-down Omega {jd1:.4f} (H = 1) vs {jd7:.4f} (H = 7, {100 * (jd1 / jd7 - 1):+.1f} %); "
        f"peak X1/Z {p1.T_abs:.3f} vs {p7.T_abs:.3f}"
        if p1 and p7
        else "n/a",
        "multi-harmonic balance with AFT; H = 7 agrees with converged time integration to 5e-4",
    )


def _fig6(R: _Run) -> None:
    """Fig 6: the friction-force history over the upward sweep at Zhat = 0.055."""
    iso, state, sweep_step = R.iso, R.state, R.sweep_step
    sw = state["sweep0.055"]
    h = sw.history
    t, F, om = h["t"], h["force"], h["omega"]
    # the upward half of the sweep (the paper's Fig 6 covers omega 3 -> 50 rad/s)
    k_top = int(np.flatnonzero(np.isclose(om, om.max()))[-1]) + 1
    t, F, om = t[:k_top], F[:k_top], om[:k_top]
    fig, ax = _fig(w=9.0)
    ax.plot(t, F, lw=0.4)
    ax.axhline(10.0, color="0.5", ls="--", lw=0.8)
    ax.axhline(-10.0, color="0.5", ls="--", lw=0.8)
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("friction force F [N]")
    ax.set_title("Fig 6: friction force over the upward sweep, omega 3 -> 50 rad/s, Zhat = 0.055")
    ax.grid(alpha=0.3)
    R.csv("fig06_friction_force_history", {"t_s": t, "F_N": F, "omega_rad_s": om})
    R.save(
        fig,
        "fig06_friction_force_history",
        {
            "isolator": _iso_dict(iso),
            "Zhat": 0.055,
            "points_per_cycle": 32,
            "sweep_step": sweep_step,
        },
    )
    slipping = np.abs(F) >= 10.0 * (1 - 1e-9)
    t_slip = float(t[np.argmax(slipping)]) if slipping.any() else math.nan
    # jump-down: the first step after slip where the response amplitude drops
    state["t_first_slip"] = t_slip
    state["omega_first_slip"] = float(om[np.argmax(slipping)]) if slipping.any() else math.nan


def _rows_fig6(R: _Run) -> None:
    """Summary row of Fig 6: when the contact first slips (full sweep only)."""
    wn, state, quick = R.iso.omega_n, R.state, R.quick
    if not quick:
        R.row(
            "time at which the contact first slips in the Fig 6 sweep",
            "around t = 1800 s",
            f"t = {state['t_first_slip']:.0f} s (omega = {state['omega_first_slip']:.1f} rad/s, "
            f"Omega = {state['omega_first_slip'] / wn:.4f})",
            "15 cycles per 0.1 rad/s step from 3 rad/s, as the paper",
        )


def _fig7(R: _Run) -> None:
    """Fig 7: the hysteresis loop at Omega = 0.155, time integration against HBM."""
    iso, wn, state = R.iso, R.iso.omega_n, R.state
    sw = state["sweep0.055"]
    h = sw.history
    target = 0.155 * wn
    om = h["omega"]
    k_top = int(np.flatnonzero(np.isclose(om, om.max()))[-1]) + 1
    steps = np.unique(np.round(om[:k_top], 9))
    w_sel = float(steps[np.argmin(np.abs(steps - target))])
    idx = np.flatnonzero(np.isclose(om[:k_top], w_sel))
    last = idx[-33:]  # last cycle of that step (32 points per cycle)
    u, F = h["u"][last], h["force"][last]
    r = state["frf0.055"]
    # HBM loop on the upper branch at the same frequency: largest-U solution there
    cand = np.flatnonzero(np.abs(np.diff(np.sign(r.omega - w_sel))) > 0)
    Uh = max(
        float(np.interp(w_sel, r.omega[[k, k + 1]], r.U[[k, k + 1]]))
        if r.omega[k] != r.omega[k + 1]
        else r.U[k]
        for k in cand
    )
    uh, Fh = hysteresis_loop(iso, Uh, 361)
    fig, ax = _fig()
    ax.plot(1e3 * uh, Fh, "-", label=f"HBM loop, U = {1e3 * Uh:.2f} mm")
    ax.plot(
        1e3 * (u - 0.5 * (u.max() + u.min())),
        F,
        ".",
        ms=3,
        label="time integration, last cycle (offset removed)",
    )
    ax.set_xlabel("relative displacement u [mm]")
    ax.set_ylabel("friction force F [N]")
    ax.set_title(
        f"Fig 7: hysteresis loop at Omega = {w_sel / wn:.4f}\n(upward sweep, Zhat = 0.055)"
    )
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    R.csv("fig07_hysteresis_loop", {"u_time_m": u, "F_time_N": F, "u_hbm_m": uh, "F_hbm_N": Fh})
    R.save(
        fig,
        "fig07_hysteresis_loop",
        {"isolator": _iso_dict(iso), "Zhat": 0.055, "omega": w_sel, "Omega": w_sel / wn},
    )


def _fig9(R: _Run, zhats: list[float], letter: str) -> None:
    """Fig 9a/b: friction against frictionless QZS against the linear isolator."""
    iso, state = R.iso, R.state
    fig, ax = _fig(w=8.4)
    cols: dict[str, Any] = {}
    win = (0.02, 1.6)  # wide enough for the linear isolator's resonance at Omega = 1
    lin = _frf(iso.linear(), zhats[0], win)
    ax.plot(lin.Omega, lin.T_abs, "k:", lw=1.2, label="linear isolator")
    cols.update(_frf_columns("linear", lin))
    for i, zh in enumerate(zhats):
        rf = _frf(iso, zh, win)
        rq = _frf(iso.without_friction(), zh, win)
        _plot_frf(ax, rq, f"QZS, Zhat = {zh}", f"C{i}", alpha=0.45, lw=1.2)
        _plot_frf(ax, rf, f"QZS dry friction, Zhat = {zh}", f"C{i}", lw=1.8)
        cols.update(_frf_columns(f"fric_{zh}", rf))
        cols.update(_frf_columns(f"qzs_{zh}", rq))
        state[f"fig9_{zh}"] = (rf, rq)
    ax.set_xlim(*win)
    ax.set_yscale("log")
    ax.set_xlabel(r"$\Omega$")
    ax.set_ylabel("absolute transmissibility X/Z")
    ax.set_title(f"Fig 9{letter}: slip force 10 N, zeta 0.015 (faint: QZS; circles: unstable)")
    # outside the axes: inside, any corner covers one of the curves (the linear isolator's)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
    ax.grid(alpha=0.3, which="both")
    R.csv(f"fig09{letter}_friction_vs_qzs_vs_linear", cols)
    R.save(
        fig,
        f"fig09{letter}_friction_vs_qzs_vs_linear",
        {"isolator": _iso_dict(iso), "Zhat": zhats, "Omega_window": win},
    )


def _rows_fig9(R: _Run) -> None:
    """Summary rows of Fig 9: stick-slip ranges (sec 4.1) and the low-frequency end."""
    state = R.state
    for zh, (pa, pb) in {0.045: (0.148, 0.176), 0.065: (0.146, 0.191)}.items():
        rf, _ = state[f"fig9_{zh}"]
        R.row(
            f"stick-slip Omega range, Zhat = {zh} (sec 4.1, Fig 9b)",
            f"[{pa}, {pb}]",
            _fmt_ranges(_ranges(rf)),
            "read off plots in the paper; ours located to 1e-8 on the continued branch",
        )
    R.row(
        "X/Z at Omega = 0.02 (no quasi-static end at QZS, README Errata)",
        "1.2-1.8 (read off its Fig 9; README Errata)",
        ", ".join(
            f"{float(state[f'fig9_{zh}'][0].T_abs[0]):.2f} at Zhat = {zh}"
            for zh in (0.035, 0.045, 0.055, 0.065)
        ),
        "first point of the continued branch, a genuine solution (not X = Z)",
    )


def _log_frf_axes(ax: Any, title: str, kind: str = "abs") -> None:
    """The axes of the transmissibility figures 10-13: the paper's Omega window, log scale,
    legend and grid; ``kind`` "abs" (X/Z) or "rel" (U/Z)."""
    ax.set_xlim(*OMEGA_WINDOW)
    ax.set_yscale("log")
    ax.set_xlabel(r"$\Omega$")
    ax.set_ylabel(
        "absolute transmissibility X/Z" if kind == "abs" else "relative transmissibility U/Z"
    )
    ax.set_title(title)
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3, which="both")


def _fig10(R: _Run) -> None:
    """Fig 10: QZS damping ratios against friction without viscous damping."""
    iso = R.iso
    fig, ax = _fig()
    cols: dict[str, Any] = {}
    zetas = [0.01, 0.02, 0.03, 0.04, 0.05]
    for i, z in enumerate(zetas):
        rq = _frf(iso.without_friction().replace(zeta=z), 0.045)
        _plot_frf(ax, rq, f"QZS, zeta = {z}", f"C{i}")
        cols.update(_frf_columns(f"qzs_zeta{z}", rq))
    rf = _frf(iso.replace(zeta=0.0), 0.045)
    _plot_frf(ax, rf, "QZS dry friction, zeta = 0, 10 N", "k")
    cols.update(_frf_columns("fric_zeta0", rf))
    _log_frf_axes(ax, "Fig 10: Zhat = 0.045 (circles: unstable)")
    R.csv("fig10_damping_ratios", cols)
    R.save(
        fig,
        "fig10_damping_ratios",
        {"isolator": _iso_dict(iso), "Zhat": 0.045, "qzs_zetas": zetas, "friction_zeta": 0.0},
    )


def _fig11_12(R: _Run) -> None:
    """Figs 11-12: viscous damping, absolute and relative transmissibility."""
    iso, state = R.iso, R.state
    zetas = [0.0, 0.005, 0.01, 0.015, 0.03]
    res = {z: _frf(iso.replace(zeta=z), 0.045) for z in zetas}
    for kind, num in (("abs", 11), ("rel", 12)):
        fig, ax = _fig()
        for i, z in enumerate(zetas):
            _plot_frf(ax, res[z], f"zeta = {z}", f"C{i}", kind)
        _log_frf_axes(ax, f"Fig {num}: slip force 10 N, Zhat = 0.045 (circles: unstable)", kind)
        stem = f"fig{num}_viscous_damping_{'absolute' if kind == 'abs' else 'relative'}"
        R.csv(stem, {k: v for z in zetas for k, v in _frf_columns(f"zeta{z}", res[z]).items()})
        R.save(fig, stem, {"isolator": _iso_dict(iso), "Zhat": 0.045, "zetas": zetas})
    state["fig11"] = res


def _fig13(R: _Run) -> None:
    """Fig 13: the slip force."""
    iso, state = R.iso, R.state
    forces = [5.0, 10.0, 15.0, 20.0, 30.0, math.inf]
    fig, ax = _fig()
    cols: dict[str, Any] = {}
    peaks = {}
    for i, sf in enumerate(forces):
        r = _frf(iso.replace(zeta=0.001, slip_force=sf), 0.045)
        _plot_frf(ax, r, "QZS (no friction)" if math.isinf(sf) else f"slip force {sf:g} N", f"C{i}")
        cols.update(_frf_columns(f"sf{sf:g}", r))
        pk = r.peak("abs")
        # no resonance peak in the window: its largest value, at the window edge
        peaks[sf] = (pk.T_abs, True) if pk else (float(np.max(r.T_abs[r.in_window])), False)
    _log_frf_axes(ax, "Fig 13: zeta = 0.001, Zhat = 0.045 (circles: unstable)")
    R.csv("fig13_slip_force", cols)
    R.save(
        fig,
        "fig13_slip_force",
        {
            "isolator": _iso_dict(iso.replace(zeta=0.001)),
            "Zhat": 0.045,
            "slip_forces_N": [str(f) for f in forces],
        },
    )
    state["fig13_peaks"] = peaks


def _rows_fig13(R: _Run) -> None:
    """Summary rows of Fig 13: peaks against slip force, the dead weight (sec 4.4)."""
    iso, state = R.iso, R.state
    pk = state["fig13_peaks"]
    R.row(
        "resonance peak decreases with slip force (sec 4.4)",
        "smaller slip force, smaller peak",
        ", ".join(
            f"{'inf' if math.isinf(k) else f'{k:g}'} N: {v:.2f}"
            + ("" if is_peak else " (no peak: largest value, at the window edge)")
            for k, (v, is_peak) in pk.items()
        ),
        "peak X/Z on the continued branch in the window (or its largest value, at the window "
        "edge, where the branch has no peak inside the window)",
    )
    R.row(
        "dead weight the slip force must exceed (sec 4.4)",
        "mg = 9.81 N",
        f"mg = {iso.m * G0:.2f} N",
        "so 5 N, the best isolator of Fig 13, is not admissible",
    )


def _fig14(R: _Run) -> None:
    """Fig 14: a random base acceleration record and its PSD."""
    state, S0, duration = R.state, R.S0, R.duration
    exc = white_noise(S0, (1.0, 500.0), duration, 5000.0, seed=0)
    f, S = psd(exc.acc, exc.fs, nperseg=4096)
    fig, (a1, a2) = _fig(2, w=5.6)
    n = int(2.0 * exc.fs)
    a1.plot(exc.t[:n], exc.acc[:n], lw=0.5)
    a1.set_xlabel("time [s]")
    a1.set_ylabel("base acceleration [m/s^2]")
    a1.set_title("Fig 14a: random base acceleration (first 2 s)")
    a2.semilogy(f, S, lw=0.8, label="Welch PSD")
    a2.axhline(S0, color="C3", ls="--", label=f"S0 = {S0:.3f} (m/s^2)^2/Hz (0.1 g^2/Hz)")
    a2.set_xlim(0, 1000)
    a2.set_ylim(1e-6 * G0**2, G0**2)
    a2.set_xlabel("frequency [Hz]")
    a2.set_ylabel("acceleration PSD [(m/s^2)^2/Hz]")
    a2.set_title("Fig 14b: its PSD")
    a2.legend(fontsize=8)
    for a in (a1, a2):
        a.grid(alpha=0.3)
    R.csv(
        "fig14_random_base_acceleration",
        {"f_Hz": f, "psd_m2_s-4_per_Hz": S, "t_s": exc.t[:n], "acc_m_s2": exc.acc[:n]},
    )
    R.save(
        fig,
        "fig14_random_base_acceleration",
        {
            "S0_g2_per_Hz": 0.1,
            "band_Hz": [1, 500],
            "fs_Hz": 5000,
            "duration_s": duration,
            "seed": 0,
            "nperseg": 4096,
        },
    )
    inband = (f > 2) & (f < 498)
    state["fig14_level"] = float(np.mean(S[inband]))


def _rows_fig14(R: _Run) -> None:
    """Summary row of Fig 14: the input PSD level in band (sec 5)."""
    state, S0 = R.state, R.S0
    R.row(
        "input PSD level in band (sec 5)",
        f"0.1 g^2/Hz = {S0:.4f} (m/s^2)^2/Hz",
        f"{state['fig14_level']:.4f} (m/s^2)^2/Hz = {state['fig14_level'] / G0**2:.4f} g^2/Hz",
        "Welch mean over 2-498 Hz of one record",
    )


def _fig15(R: _Run) -> None:
    """Fig 15: response PSDs of four isolators, mean and spread over seeds."""
    iso, state, S0, n_runs, duration = R.iso, R.state, R.S0, R.n_runs, R.duration
    cases = [
        ("linear isolator", iso.linear()),
        ("QZS isolator", iso.without_friction()),
        ("QZS dry friction, 10 N", iso),
        ("QZS dry friction, 50 N", iso.replace(slip_force=50.0)),
    ]
    fig, ax = _fig()
    cols: dict[str, Any] = {}
    stats = {}
    kept = []
    for name, i in cases:
        mc = monte_carlo(
            i,
            n_runs,
            S0,
            duration=duration,
            seed=1,
            transient=2.0,
            nperseg=4096,
            progress=False,
        )
        kept.append(mc)
        mc.plot(ax, label=f"{name}: RMS {mc.rms_mean:.2f} +- {mc.rms_std:.2f} m/s^2")
        key = name.split(",")[-1].strip().replace(" ", "_")
        cols["f_Hz"] = mc.f
        cols[f"{key}_psd_mean_m2_s-4_per_Hz"] = mc.psd_mean
        cols[f"{key}_psd_std_m2_s-4_per_Hz"] = mc.psd_std
        peak_f = float(mc.f[1:][np.argmax(mc.psd_mean[1:])])
        stats[name] = (mc.rms_mean, mc.rms_std, peak_f, float(mc.slip_fraction.mean()))
    ax.set_xlim(1, 500)
    top = max(float(np.max(mc_.psd_mean[(mc_.f > 1) & (mc_.f < 495)])) for mc_ in kept)
    low = min(float(np.min(mc_.psd_mean[(mc_.f > 1) & (mc_.f < 495)])) for mc_ in kept)
    ax.set_ylim(low / 3, top * 3)
    ax.set_title(f"Fig 15: response acceleration PSD, mean +- std over {n_runs} seeds")
    ax.legend(fontsize=7)
    R.csv("fig15_response_psd", cols)
    R.save(
        fig,
        "fig15_response_psd",
        {
            "S0_g2_per_Hz": 0.1,
            "band_Hz": [1, 500],
            "fs_Hz": 5000,
            "duration_s": duration,
            "runs": n_runs,
            "seed": 1,
            "transient_s": 2.0,
            "nperseg": 4096,
        },
    )
    state["fig15"] = stats


def _rows_fig15(R: _Run) -> None:
    """Summary rows of Fig 15: the natural frequency and the ordering (sec 5)."""
    iso, state = R.iso, R.state
    st = state["fig15"]
    R.row(
        "natural frequency f_n (sec 5)",
        "22.51 Hz",
        f"{iso.f_n:.2f} Hz (linear response PSD peaks at {st['linear isolator'][2]:.2f} Hz)",
        "PSD peak on a 1.22 Hz grid",
    )
    order = sorted(st, key=lambda k: st[k][0])
    R.row(
        "Fig 15 ordering of the response",
        "10 N smallest; 50 N between 10 N and QZS; QZS lowers the resonance",
        "; ".join(
            f"{k}: RMS {st[k][0]:.2f} +- {st[k][1]:.2f} m/s^2, peak {st[k][2]:.1f} Hz"
            for k in order
        ),
        "mean +- std over seeds; the paper shows one record",
    )


def _write_summary(R: _Run) -> dict[str, Any]:
    """summary.md and summary.json from the rows and parameters collected."""
    quick, out, progress = R.quick, R.out, R.progress
    total = time.perf_counter() - R.t0
    lines = [
        "# qzsfric reproduce: the paper's numbers against qzsfric",
        "",
        f"Mode: {'quick' if quick else 'full'}; total {total:.1f} s. "
        "Figures and CSVs in this directory;",
        "parameters of each figure in `<figure>.parameters.json`.",
        "",
        "| quantity | paper | qzsfric | note |",
        "|---|---|---|---|",
    ]
    for r in R.rows:
        lines.append(f"| {r['quantity']} | {r['paper']} | {r['qzsfric']} | {r['note']} |")
    lines += [
        "",
        "Values the paper leaves unstated (see the README's Errata), as chosen here:",
        "",
        *(f"- {c}" for c in CHOICES),
    ]
    (out / "summary.md").write_text("\n".join(lines) + "\n")
    (out / "summary.json").write_text(
        json.dumps(
            {
                "mode": "quick" if quick else "full",
                "seconds": total,
                "rows": R.rows,
                "choices": CHOICES,
                "figures": R.params,
            },
            indent=2,
            default=_json,
        )
    )
    if progress:
        print(
            f"qzsfric reproduce: {len(R.params)} figures, summary.md and summary.json in {out} "
            f"({total:.1f} s)"
        )
    return {"rows": R.rows, "out": str(out), "seconds": total}
