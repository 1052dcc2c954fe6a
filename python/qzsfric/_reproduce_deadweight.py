"""``qzsfric reproduce``: the Table 1 isolator carrying its own weight through the contact.

One figure (``deadweight``: (a) drift per cycle along the Fig 5 branch, by the steady-ratchet
harmonic balance and by the Fig 5 stepped-sine sweep; (b) the ratchet-free boundary over the
paper's window against its amplitudes; (c) the smallest slip force that keeps the paper's
amplitude range ratchet-free; (d) the slider's position under the Fig 14-15 noise, with and
without the weight on the contact: sink rate and wander), its CSVs and summary rows.

``--quick`` uses the quick settings of the run: the Fig 5 sweep in 0.5 rad/s steps, the Fig 15
noise campaign's fewer and shorter runs, and coarser boundary and slip-force grids.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ._frf import frf
from ._ratchet import ratchet_free_amplitude
from .continuation import ContinuationOptions
from .isolator import Isolator
from .montecarlo import monte_carlo
from .timedomain import paper_omegas, stepped_sine

ZHAT_FIG5 = 0.055
ZHAT_RANGE = (0.015, 0.065)  # the paper's amplitudes (Figs 8-9)
WINDOW = (0.02, 0.40)
# the Fig 15 campaign's noise settings (reproduce._fig15); S0, runs, duration come from the run
MC_SEED = 1
MC_TRANSIENT = 2.0  # s
MC_NPERSEG = 4096


def smallest_safe_slip_force(iso: Isolator, omega: float, z_max: float) -> float:
    """Smallest slip force [N] (> static_load) with ratchet_free_amplitude >= z_max at omega,
    to 1e-9 of the static load, on the safe side (the amplitude at the returned force is
    >= z_max). Brent's method on the bracket that doubles the slip force until it holds (the
    boundary grows with the slip force): 12-21 amplitude evaluations where bisection to the
    same tolerance takes about 35."""
    from scipy.optimize import brentq

    lo = iso.static_load * (1 + 1e-9) + 1e-9

    def excess(slip_force: float) -> float:
        return float(ratchet_free_amplitude(iso.replace(slip_force=slip_force), omega)) - z_max

    if excess(lo) >= 0:
        return lo
    hi = max(2.0 * iso.slip_force, lo * 2)
    while excess(hi) < 0:
        hi *= 2.0
        if hi > 1e6 * iso.slip_force:
            return float("inf")
    tol = 1e-9 * lo
    r = float(brentq(excess, lo, hi, xtol=tol, rtol=1e-12))
    while excess(r) < 0:  # Brent's answer may sit within tol below the root
        r += tol
    return r


def hb_drift_at(iso: Isolator, Z: float, omega: np.ndarray, h: int) -> np.ndarray:
    """The steady-ratchet harmonic-balance drift per cycle [m] at each frequency ``omega``
    [rad/s]: the start solution of a branch begun at that frequency (H = ``h``, all orders
    with the drift), so no interpolation between branch points enters a comparison with it.

    Over the section's window the branch at Zhat = 0.055 is single-valued and stable, so the
    start solution is the steady state the sweep settles on. A linear interpolation of the
    continued branch is off by up to 5 % in the first step after the slip onset, where the
    drift grows fastest.
    """
    opt = ContinuationOptions(refine=False)
    # a sweep visits each frequency twice (up and down): solve each once
    uniq, back = np.unique(np.asarray(omega, dtype=float), return_inverse=True)
    out = np.empty(len(uniq))
    for i, w in enumerate(uniq):
        r = frf(
            iso,
            Z,
            omega=(w, w * (1 + 1e-9)),
            harmonics=h,
            full_harmonics=True,
            options=opt,
            warn=False,
            stability=False,  # the continued branch over the window is stable throughout
        )
        j = int(np.argmin(np.abs(r.omega - w)))
        out[i] = r.drift_per_cycle[j]
    return out[back.reshape(-1)]


def deadweight_section(R: Any, iso0: Isolator, quick: bool) -> None:
    """Adds the deadweight figure, CSVs and summary rows to the reproduce run ``R``.

    Uses ``R.sweep_step`` (the Fig 5 sweep step [rad/s]), ``R.S0``, ``R.n_runs`` and
    ``R.duration`` (the Fig 14-15 noise), so ``--quick`` coarsens this section as it does the
    paper's figures.
    """
    iso = iso0.with_deadweight()
    wn = iso.omega_n
    state: dict[str, Any] = {}
    h = 7  # the steady ratchet at H = 7 costs well under a second

    def run() -> None:
        Z = ZHAT_FIG5 * iso.a
        r = frf(
            iso,
            Z,
            omega=(WINDOW[0] * wn, WINDOW[1] * wn),
            harmonics=h,
            full_harmonics=True,
            warn=False,
        )
        # (b) the Fig 5 sweep (3 -> 50 -> 3 rad/s, 10 + 5 cycles per step) on the same isolator
        oms = paper_omegas(3.0, 50.0, R.sweep_step)
        sw = stepped_sine(iso, Z, oms)
        n_up = int(np.argmax(oms)) + 1
        sw_Om = sw.omega / wn
        hb_sw = hb_drift_at(iso, Z, sw.omega, h)
        both = (sw.drift_per_cycle != 0) & (hb_sw != 0) & np.isfinite(hb_sw)
        rel = np.full(len(oms), np.nan)
        rel[both] = np.abs(sw.drift_per_cycle[both] / hb_sw[both] - 1.0)
        # (d) the slider under the Fig 14-15 noise, with and without the weight on the contact
        mc_kw = dict(
            duration=R.duration,
            seed=MC_SEED,
            transient=MC_TRANSIENT,
            nperseg=MC_NPERSEG,
            progress=False,
        )
        mc = monte_carlo(iso, R.n_runs, R.S0, **mc_kw)
        mc0 = monte_carlo(iso.replace(static_load=0.0), R.n_runs, R.S0, **mc_kw)

        om = np.linspace(WINDOW[0], WINDOW[1], 40 if quick else 120)
        zsafe = ratchet_free_amplitude(iso, om * wn) / iso.a
        om_sf = np.linspace(WINDOW[0], WINDOW[1], 6 if quick else 16)
        sf = np.array([smallest_safe_slip_force(iso, w * wn, ZHAT_RANGE[1] * iso.a) for w in om_sf])
        R.csv(
            "deadweight_drift",
            {
                "Omega": r.Omega,
                "drift_per_cycle_m": r.drift_per_cycle,
                "stable": r.stable,
                "stuck": r.stuck,
            },
        )
        R.csv(
            "deadweight_sweep_drift",
            {
                "sweep_direction": np.where(np.arange(len(oms)) < n_up, "up", "down"),
                "sweep_omega_rad_s": sw.omega,
                "sweep_Omega": sw_Om,
                "sweep_T_abs_first_harmonic": sw.T_abs,
                "sweep_slipped": sw.slipped,
                "sweep_drift_per_cycle_m": sw.drift_per_cycle,
                "hb_drift_per_cycle_m": hb_sw,
                "relative_difference": rel,
            },
        )
        R.csv("deadweight_boundary", {"Omega": om, "Zhat_ratchet_free": zsafe})
        R.csv("deadweight_slip_force", {"Omega": om_sf, "smallest_safe_slip_force_N": sf})
        R.csv(
            "deadweight_sink_rate",
            {
                "run": np.arange(R.n_runs),
                "static_load_N": np.full(R.n_runs, iso.static_load),
                "drift_m": mc.drift,
                "sink_rate_m_s": mc.sink_rate,
                **{f"w_m@t={t:.4f}": mc.wander[:, k] for k, t in enumerate(mc.wander_times)},
                "no_load_drift_m": mc0.drift,
                "no_load_sink_rate_m_s": mc0.sink_rate,
                **{
                    f"no_load_w_m@t={t:.4f}": mc0.wander[:, k]
                    for k, t in enumerate(mc0.wander_times)
                },
            },
        )
        fig, ax = R_fig()
        st = r.stable
        every = max(1, round(0.5 / R.sweep_step))  # markers every 0.5 rad/s (all in the CSV)
        ax[0].plot(
            sw_Om[:n_up],
            sw.drift_per_cycle[:n_up] * 1e3,
            "^",
            mfc="none",
            c="C2",
            ms=4,
            markevery=every,
            label="sweep, increasing omega",
        )
        ax[0].plot(
            sw_Om[n_up:],
            sw.drift_per_cycle[n_up:] * 1e3,
            "x",
            c="C3",
            ms=4,
            markevery=every,
            label="sweep, decreasing omega",
        )
        ax[0].plot(
            r.Omega,
            np.where(st, r.drift_per_cycle, np.nan) * 1e3,
            c="C0",
            label=f"steady ratchet (HBM, H = {h})",
        )
        if not st.all():
            ax[0].plot(
                r.Omega,
                np.where(st, np.nan, r.drift_per_cycle) * 1e3,
                "--",
                c="C0",
                lw=1,
                label="HBM unstable",
            )
        ax[0].set_xlim(*WINDOW)
        ax[0].set_xlabel(r"$\Omega$")
        ax[0].set_ylabel("drift per cycle [mm]")
        ax[0].set_title(f"(a) drift per cycle, Zhat = {ZHAT_FIG5} (Fig 5)")
        ax[0].legend(fontsize=7)
        ax[1].plot(om, zsafe, c="C3", label="ratchet-free boundary")
        ax[1].axhspan(*ZHAT_RANGE, color="0.9", label="paper's amplitudes")
        ax[1].set_ylim(0, 0.12)
        ax[1].set_title("(b) ratchet-free base amplitude")
        ax[1].set_xlabel(r"$\Omega$")
        ax[1].set_ylabel("Zhat")
        ax[1].legend(fontsize=7)
        ax[2].plot(om_sf, sf, "o-", c="C2")
        ax[2].axhline(iso.slip_force, c="0.5", lw=0.8, label="Table 1: 10 N")
        ax[2].legend(fontsize=7)
        ax[2].set_xlabel(r"$\Omega$")
        ax[2].set_ylabel("smallest ratchet-free slip force [N]")
        ax[2].set_title(f"(c) least slip force, no ratchet to Zhat = {ZHAT_RANGE[1]}")
        tw = np.concatenate([[0.0], mc.wander_times])
        for k in range(R.n_runs):
            ax[3].plot(
                tw,
                np.concatenate([[0.0], mc.wander[k]]),
                "o-",
                c="C1",
                ms=3,
                lw=0.8,
                label=f"weight on the contact: {mc.sink_rate_mean * 1e3:.0f} mm/s"
                if k == 0
                else None,
            )
            ax[3].plot(
                tw,
                np.concatenate([[0.0], mc0.wander[k]]),
                "s-",
                c="C4",
                ms=3,
                lw=0.8,
                label=f"no static load: {mc0.sink_rate_mean * 1e3:.1f} mm/s" if k == 0 else None,
            )
        ax[3].set_xlabel("time [s]")
        ax[3].set_ylabel("slider position w [m]")
        ax[3].set_title(f"(d) slider, Fig 14 noise, {R.n_runs} seeds x {R.duration:g} s")
        ax[3].legend(fontsize=7)
        R.save(
            fig,
            "deadweight",
            {
                "static_load_N": iso.static_load,
                "harmonics": h,
                "Zhat": ZHAT_FIG5,
                "Zhat_range": ZHAT_RANGE,
                "window_Omega": WINDOW,
                "sweep_rad_s": [3.0, 50.0, R.sweep_step],
                "cycles_per_step": "10 settle + 5 record (15, as the paper)",
                "noise": {
                    "S0_g2_per_Hz": 0.1,
                    "band_Hz": [1, 500],
                    "fs_Hz": 5000,
                    "duration_s": R.duration,
                    "runs": R.n_runs,
                    "seed": MC_SEED,
                    "transient_s": MC_TRANSIENT,
                    "nperseg": MC_NPERSEG,
                },
            },
        )
        state.update(
            r=r, zsafe=zsafe, om=om, sf=sf, sw=sw, hb_sw=hb_sw, rel=rel, both=both, mc=mc, mc0=mc0
        )

    def R_fig() -> tuple[Any, Any]:
        import matplotlib.pyplot as plt

        return plt.subplots(1, 4, figsize=(18.0, 4.0), constrained_layout=True)

    R.step(
        "Deadweight through the contact: ratchet, boundary, slip force, sink rate "
        f"({R.n_runs} runs x {R.duration:g} s x 2)",
        run,
    )
    r, zsafe, sf = state["r"], state["zsafe"], state["sf"]
    sw, rel, both, mc, mc0 = state["sw"], state["rel"], state["both"], state["mc"], state["mc0"]
    moving = r.drift_per_cycle[~r.stuck]
    R.row(
        "sink per cycle at Zhat = 0.055 with the weight on the contact (not in the paper)",
        "- (deadweight-free thresholds)",
        f"up to {-r.drift_per_cycle.min() * 1e3:.2f} mm per cycle; ratchets on "
        f"{moving.size / r.drift_per_cycle.size:.0%} of the branch",
        f"steady-ratchet harmonic balance (H = {h}), static_load = m g = 9.81 N",
    )
    hb_sw = state["hb_sw"]
    agree = int(np.sum((sw.drift_per_cycle == 0) == (hb_sw == 0)))
    R.row(
        "drift per cycle along the Fig 5 sweep, Zhat = 0.055, weight on the contact "
        "(not in the paper)",
        "- (deadweight-free thresholds)",
        f"sweep up to {-sw.drift_per_cycle.min() * 1e3:.2f} mm per cycle; against the HBM "
        f"drift at {int(both.sum())} of {len(sw.omega)} steps where both slip: relative "
        f"difference median {np.nanmedian(rel):.1e}, max {np.nanmax(rel):.1e}; stick or slip "
        f"the same at {agree} of {len(sw.omega)} steps",
        f"stepped sine 3 -> 50 -> 3 rad/s in {R.sweep_step:g} rad/s, 10 + 5 cycles per step, "
        f"drift over the 5 record cycles; HBM H = {h} solved at each step's frequency; the "
        f"largest difference at Omega = {sw.omega[np.nanargmax(rel)] / wn:.3f}, where the "
        f"drift is {hb_sw[np.nanargmax(rel)] * 1e3:.2f} mm per cycle",
    )
    R.row(
        "ratchet-free base amplitude over Omega 0.02-0.40 (not in the paper)",
        "- (sec 4.4: slip force > deadweight)",
        f"Zhat {zsafe.min():.4f} .. {zsafe.max():.4f}",
        "largest Z with no slip in any stable steady state",
    )
    R.row(
        "sink rate under the Fig 14 noise (0.1 g^2/Hz), weight on the contact (not in the paper)",
        "- (deadweight-free thresholds)",
        f"{mc.sink_rate_mean * 1e3:.0f} +- {mc.sink_rate_std * 1e3:.0f} mm/s; slider spread "
        f"{mc.wander_std * 1e3:.0f} mm after {mc.wander_times[-1]:.0f} s (no static load: "
        f"{mc0.sink_rate_mean * 1e3:.1f} +- {mc0.sink_rate_std * 1e3:.1f} mm/s, spread "
        f"{mc0.wander_std * 1e3:.0f} mm)",
        f"mean +- std over {R.n_runs} seeds of {R.duration:g} s (first {MC_TRANSIENT:g} s "
        "discarded), the Fig 15 campaign's noise and seeds",
    )
    R.row(
        "smallest slip force keeping Zhat <= 0.065 ratchet-free (not in the paper)",
        "10 N (Table 1)",
        f"{np.nanmin(sf):.1f} .. {np.nanmax(sf):.1f} N over Omega 0.02-0.40",
        "per frequency, root of the boundary in the slip force (Brent, to 1e-9 of the static load)",
    )
