"""``qzsfric reproduce``: the Table 1 isolator carrying its own weight through the contact.

One figure (``deadweight``: drift per cycle along the Fig 5 branch, ratchet-free boundary
over the paper's window against its amplitudes, and the smallest slip force that keeps the
paper's amplitude range ratchet-free), its CSVs and summary rows.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ._frf import frf
from ._ratchet import ratchet_free_amplitude
from .isolator import Isolator

ZHAT_FIG5 = 0.055
ZHAT_RANGE = (0.015, 0.065)  # the paper's amplitudes (Figs 8-9)
WINDOW = (0.02, 0.40)


def smallest_safe_slip_force(iso: Isolator, omega: float, z_max: float) -> float:
    """Smallest slip force [N] (> static_load) with ratchet_free_amplitude >= z_max at omega,
    by bisection on the slip force (the boundary grows with it)."""
    lo = iso.static_load * (1 + 1e-9) + 1e-9
    hi = max(2.0 * iso.slip_force, lo * 2)
    while float(ratchet_free_amplitude(iso.replace(slip_force=hi), omega)) < z_max:
        hi *= 2.0
        if hi > 1e6 * iso.slip_force:
            return float("inf")
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        if float(ratchet_free_amplitude(iso.replace(slip_force=mid), omega)) >= z_max:
            hi = mid
        else:
            lo = mid
    return hi


def deadweight_section(R: Any, iso0: Isolator, quick: bool) -> None:
    """Adds the deadweight figure, CSVs and summary rows to the reproduce run ``R``."""
    iso = iso0.with_deadweight()
    wn = iso.omega_n
    state: dict[str, Any] = {}

    def run() -> None:
        h = 3 if quick else 7
        r = frf(
            iso,
            ZHAT_FIG5 * iso.a,
            omega=(WINDOW[0] * wn, WINDOW[1] * wn),
            harmonics=h,
            full_harmonics=True,
            warn=False,
        )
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
        R.csv("deadweight_boundary", {"Omega": om, "Zhat_ratchet_free": zsafe})
        R.csv("deadweight_slip_force", {"Omega": om_sf, "smallest_safe_slip_force_N": sf})
        fig, ax = R_fig()
        ax[0].plot(r.Omega, r.drift_per_cycle * 1e3, c="C0")
        ax[0].set_xlabel(r"$\Omega$")
        ax[0].set_ylabel("drift per cycle [mm]")
        ax[0].set_title(f"Zhat = {ZHAT_FIG5}, H = {h}")
        ax[1].plot(om, zsafe, c="C3", label="ratchet-free boundary")
        ax[1].axhspan(*ZHAT_RANGE, color="0.9", label="paper's amplitudes")
        ax[1].set_ylim(0, 0.12)
        ax[1].set_xlabel(r"$\Omega$")
        ax[1].set_ylabel("Zhat")
        ax[1].legend()
        ax[2].plot(om_sf, sf, "o-", c="C2")
        ax[2].axhline(iso.slip_force, c="0.5", lw=0.8)
        ax[2].set_xlabel(r"$\Omega$")
        ax[2].set_ylabel("smallest ratchet-free slip force [N]")
        ax[2].set_title(f"Zhat up to {ZHAT_RANGE[1]}")
        R.save(
            fig,
            "deadweight",
            {
                "static_load_N": iso.static_load,
                "harmonics": h,
                "Zhat": ZHAT_FIG5,
                "Zhat_range": ZHAT_RANGE,
                "window_Omega": WINDOW,
            },
        )
        state.update(r=r, zsafe=zsafe, om=om, sf=sf)

    def R_fig() -> tuple[Any, Any]:
        import matplotlib.pyplot as plt

        return plt.subplots(1, 3, figsize=(14.0, 4.0), constrained_layout=True)

    R.step("Deadweight through the contact: ratchet, ratchet-free boundary, slip force", run)
    r, zsafe, sf = state["r"], state["zsafe"], state["sf"]
    moving = r.drift_per_cycle[~r.stuck]
    R.row(
        "sink per cycle at Zhat = 0.055 with the weight on the contact (not in the paper)",
        "- (deadweight-free thresholds)",
        f"up to {-r.drift_per_cycle.min() * 1e3:.2f} mm per cycle; ratchets on "
        f"{moving.size / r.drift_per_cycle.size:.0%} of the branch",
        "steady-ratchet harmonic balance, static_load = m g = 9.81 N",
    )
    R.row(
        "ratchet-free base amplitude over Omega 0.02-0.40 (not in the paper)",
        "- (sec 4.4: slip force > deadweight)",
        f"Zhat {zsafe.min():.4f} .. {zsafe.max():.4f}",
        "largest Z with no slip in any stable steady state",
    )
    R.row(
        "smallest slip force keeping Zhat <= 0.065 ratchet-free (not in the paper)",
        "10 N (Table 1)",
        f"{np.nanmin(sf):.1f} .. {np.nanmax(sf):.1f} N over Omega 0.02-0.40",
        "per frequency, bisection on the slip force",
    )
