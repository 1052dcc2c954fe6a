"""The steady ratchet (not a test): the H = 7 drift-per-cycle curve by harmonic balance next to
the long time integration that gives the same drift, in one run.

Table 1 isolator carrying its own weight through the contact (static_load = m g = 9.81 N,
slip_force = 10 N), Z = 0.055 a. Harmonic balance: the whole branch over Omega = 0.02..0.6 with
Hill stability (medians of 3 runs). Time integration: qzsfric's event-located integrator
(``qf.simulate``) for 60 cycles at each of a few frequencies, the drift per cycle from the
slider's position at whole periods over the last 10 cycles. Timings as ratios in the same run.

    python benches/bench_ratchet.py
"""

from __future__ import annotations

import math
import statistics
import time

import numpy as np
import qzsfric as qf

ISO = qf.Isolator.paper().with_deadweight()
WN = ISO.omega_n
Z = 0.055 * ISO.a
OMEGAS = [0.05, 0.1, 0.3, 0.5]


def hb_curve():
    return qf.frf(ISO, Z, omega=(0.02 * WN, 0.6 * WN), harmonics=7, full_harmonics=True)


def ti_drift(om, cycles=60, record=10):
    T = 2 * math.pi / om
    traj = qf.simulate(ISO, qf.harmonic_base(Z, om), cycles * T, fs_out=om / (2 * math.pi) * 64)
    t, w = np.asarray(traj.t), np.asarray(traj.w)
    marks = [(cycles - record) * T, cycles * T]
    wm = np.interp(marks, t, w)
    return (wm[1] - wm[0]) / record


def main():
    times = []
    for _ in range(3):
        t0 = time.perf_counter()
        r = hb_curve()
        times.append(time.perf_counter() - t0)
    t_hb = statistics.median(times)
    print(f"H = 7 ratchet curve: {len(r.omega)} points, {t_hb * 1e3:.0f} ms (median of 3)")
    per_point = t_hb / len(r.omega)
    print(
        f"{'Omega':>7} {'HB drift [m]':>14} {'TI drift [m]':>14} {'rel diff':>9} "
        f"{'TI [ms]':>8} {'TI / HB curve':>14} {'TI / HB point':>14}"
    )
    for Om in OMEGAS:
        i = int(np.argmin(np.abs(r.Omega - Om) + 10 * (~r.stable)))
        om = float(r.omega[i])
        t0 = time.perf_counter()
        d = ti_drift(om)
        t_ti = time.perf_counter() - t0
        hb = r.drift_per_cycle[i]
        print(
            f"{r.Omega[i]:7.4f} {hb:14.6e} {d:14.6e} {(hb - d) / d:9.1e} {t_ti * 1e3:8.1f} "
            f"{t_ti / t_hb:14.3f} {t_ti / per_point:14.2f}"
        )


if __name__ == "__main__":
    main()
