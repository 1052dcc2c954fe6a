"""Side-by-side benchmark of the time integration (not a pass/fail test).

1. 100 s of band-limited Gaussian base acceleration at fs = 5 kHz (1-500 Hz, one-sided PSD
   S0 = 0.1 g^2/Hz as the paper's section 5; Table 1 isolator, slip force 10 N):
   qzsfric (summary mode and full trajectory) against scipy solve_ivp RK45 with events at the
   same tolerances on a shorter slice (extrapolated linearly to 100 s), and the accuracy of both
   against a tight-tolerance qzsfric reference (rtol 1e-12).
2. The paper's stepped-sine sweep 3 -> 50 -> 3 rad/s in 0.1 rad/s steps, 15 cycles per step, at
   Zhat = 0.055.

Run: python benches/bench_timedomain.py [--repeat N] [--scipy-seconds S] [--only random|sweep]
Goals (issue 4): <= 0.04 s per 100 s run (< 80 ns per accepted step); sweep <= 0.1 s.
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import time

import numpy as np
import qzsfric as qf
from scipy import integrate, signal

G = 9.81


def random_base(duration: float = 100.0, fs: float = 5000.0, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    n = int(round(duration * fs)) + 1
    sos = signal.butter(4, [1.0, 500.0], btype="band", fs=fs, output="sos")
    x = signal.sosfilt(sos, rng.standard_normal(n + 5000))[5000:]
    s0 = 0.1 * G**2  # (m/s^2)^2 / Hz
    return x / x.std() * math.sqrt(s0 * 499.0)


CPU: list[float] = []


def median_time(fn, repeat: int) -> tuple[float, object]:
    """Median wall time; the median CPU time of the same calls is appended to CPU (on a shared
    machine the CPU time is the better estimate of the cost on a dedicated core)."""
    ts, cs, out = [], [], None
    for _ in range(repeat):
        c = time.process_time()
        t = time.perf_counter()
        out = fn()
        ts.append(time.perf_counter() - t)
        cs.append(time.process_time() - c)
    CPU.append(statistics.median(cs))
    return statistics.median(ts), out


def scipy_run(iso: qf.Isolator, acc: np.ndarray, fs: float, t_end: float, rtol: float, atol: float):
    """solve_ivp RK45 with terminal stick/slip events, restarted at each event; the base
    acceleration linearly interpolated (np.interp), steps not aligned with the samples."""
    tt = np.arange(acc.size) / fs
    return scipy_stick_slip(iso, lambda t: np.interp(t, tt, acc), t_end, rtol, atol, tt)


def scipy_stick_slip(iso: qf.Isolator, base_acc, t_end: float, rtol: float, atol: float, tt):
    """The stick/slip model in solve_ivp RK45 with terminal events from rest; base_acc(t) is
    z''; output at the times tt."""
    m, c, sf, kv, kh, a, L0 = iso.m, iso.c, iso.slip_force, iso.kv, iso.kh, iso.a, iso.L0

    def g(s):
        return (kv + kh * (1.0 - L0 / math.sqrt(s * s + a * a))) * s

    t, y, mode, w, sfz = 0.0, np.zeros(2), 0, 0.0, 0.0
    ts_all, acc_all, nfev, nev = [], [], 0, 0
    while t < t_end:
        if mode == 0:

            def rhs(t, y, w=w):
                return [y[1], -base_acc(t) - (c * y[1] + g(y[0] - w)) / m]

            def ep(t, y, w=w):
                return g(y[0] - w) - sf

            def en(t, y, w=w):
                return -g(y[0] - w) - sf

            ep.terminal = en.terminal = True
            ep.direction = en.direction = 1
            evs = [ep, en]
        else:

            def rhs(t, y, sig=mode):
                return [y[1], -base_acc(t) - (c * y[1] + sig * sf) / m]

            def ev(t, y):
                return y[1]

            ev.terminal = True
            ev.direction = -mode
            evs = [ev]
        t_eval = tt[(tt > t) & (tt <= t_end)]
        sol = integrate.solve_ivp(
            rhs, (t, t_end), y, method="RK45", rtol=rtol, atol=atol, events=evs, t_eval=t_eval
        )
        nfev += sol.nfev
        ys = np.asarray(sol.y, dtype=float).reshape(2, -1)  # no output times: a list
        if mode == 0:
            F = np.array([g(u - w) for u in ys[0]])
        else:
            F = np.full(ys.shape[1], mode * sf)
        ts_all.append(np.asarray(sol.t, dtype=float))
        acc_all.append(-(c * ys[1] + F) / m)
        if sol.status != 1:
            break
        k = next(i for i, te in enumerate(sol.t_events) if len(te))
        t = float(sol.t_events[k][0])
        y = np.array(sol.y_events[k][0])
        nev += 1
        if mode == 0:
            sfz = y[0] - w
            mode = 1 if k == 0 else -1
        else:
            y[1] = 0.0
            w = y[0] - sfz
            mode = 0
    return np.concatenate(ts_all), np.concatenate(acc_all), nfev, nev


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--scipy-seconds", type=float, default=1.0)
    ap.add_argument("--only", choices=["all", "random", "sweep"], default="all")
    args = ap.parse_args()
    print(f"cpus: {os.cpu_count()}, load average: {os.getloadavg()}")
    iso = qf.Isolator.paper()
    fs = 5000.0
    acc = random_base(100.0, fs)
    exc = qf.sampled_base(acc, fs)
    rtol, atol = 1e-8, 1e-12
    if args.only != "sweep":
        random_part(args, iso, acc, exc, fs, rtol, atol)
    if args.only != "random":
        sweep_part(args, iso)


def random_part(args, iso, acc, exc, fs, rtol, atol) -> None:
    """Every number of the README's random-run row, from this one run on this script's noise
    (random_base, seed 0; the interleaved runs add seeds 1-3)."""
    print("\n== 100 s random base acceleration, fs = 5 kHz, Table 1, slip force 10 N ==")
    print(f"base acceleration RMS {acc.std():.1f} m/s^2 ({acc.std() / G:.2f} g)")
    t_sum, s = median_time(
        lambda: qf.simulate(iso, exc, 100.0, rtol=rtol, atol=atol, summary=True), args.repeat
    )
    t_tr, tr = median_time(lambda: qf.simulate(iso, exc, 100.0, rtol=rtol, atol=atol), args.repeat)
    n = s.stats["accepted"]
    print(
        f"qzsfric summary   : {t_sum:.4f} s/run (median of {args.repeat}), {n} accepted steps, "
        f"{t_sum / n * 1e9:.0f} ns/step, {s.stats['events']} events, "
        f"slip fraction {s.slip_fraction:.3f}"
    )
    c_sum = CPU[-2]
    print(f"  (CPU time {c_sum:.4f} s/run, {c_sum / n * 1e9:.0f} ns/step)")
    print(
        f"qzsfric trajectory: {t_tr:.4f} s/run, {t_tr / n * 1e9:.0f} ns/step "
        "(500001 samples of 8 fields)"
    )
    print(f"  (CPU time {CPU[-1]:.4f} s/run, {CPU[-1] / n * 1e9:.0f} ns/step)")
    # Four records (four seeds) one at a time against interleaved on one thread.
    excs = [exc] + [qf.sampled_base(random_base(100.0, fs, seed=k), fs) for k in (1, 2, 3)]
    t_one, _ = median_time(
        lambda: [qf.simulate(iso, e, 100.0, rtol=rtol, atol=atol, summary=True) for e in excs],
        args.repeat,
    )
    t_many, many = median_time(
        lambda: qf.simulate_many(iso, excs, 100.0, rtol=rtol, atol=atol, summary=True, threads=1),
        args.repeat,
    )
    n4 = sum(m.stats["accepted"] for m in many)
    print(
        f"4 records, summary, one thread: one at a time {t_one / 4:.4f} s/run; simulate_many "
        f"(4 interleaved) {t_many / 4:.4f} s/run, {t_many / n4 * 1e9:.0f} ns/step "
        f"({t_one / t_many:.2f}x)"
    )
    print("goal: <= 0.04 s/run, < 80 ns/step")
    ref = qf.simulate(iso, exc, 100.0, rtol=1e-12, atol=1e-16)
    scale = np.sqrt(np.mean(ref.acc**2))
    err = np.abs(tr.acc - ref.acc).max() / scale
    err_rms = np.sqrt(np.mean((tr.acc - ref.acc) ** 2)) / scale
    print(
        "qzsfric accuracy vs rtol 1e-12 reference (absolute acceleration, 100 s): "
        f"max {err:.2e}, RMS {err_rms:.2e} of RMS"
    )
    # scipy on a slice.
    ts = args.scipy_seconds
    t0, c0 = time.perf_counter(), time.process_time()
    t_sc, a_sc, nfev, nev = scipy_run(iso, acc, fs, ts, rtol, atol)
    t_scipy = time.perf_counter() - t0
    c_scipy = time.process_time() - c0
    ref_slice = ref.acc[: a_sc.size]
    m = min(a_sc.size, ref_slice.size)
    err_sc = np.abs(a_sc[:m] - ref.acc[1 : m + 1]).max() / scale if m else float("nan")
    print(
        f"scipy RK45+events : {t_scipy:.2f} s for {ts:g} s ({nfev} RHS evaluations, {nev} events) "
        f"-> extrapolated {t_scipy * 100.0 / ts:.0f} s per 100 s run "
        f"({t_scipy * 100.0 / ts / t_sum:.0f}x qzsfric summary)"
    )
    print(f"  (CPU time {c_scipy:.2f} s -> {c_scipy * 100.0 / ts:.0f} s per 100 s)")
    print(f"scipy accuracy vs the same reference over {ts:g} s: max {err_sc:.2e} of RMS")


def sweep_part(args, iso) -> None:
    # Sweep, plain alternative: solve_ivp RK45 with events, 15 cycles from rest at a few
    # frequencies; its cost per cycle, interpolated in omega, extrapolated to the sweep's 941
    # steps of 15 cycles. qzsfric (DOP853 auto) on the same runs for the ratio and agreement.
    print("\n== sweep plain alternative: scipy RK45 + events, 15 cycles from rest ==")
    Z = 0.055 * iso.a
    w_s = np.array([3.0, 10.0, 20.0, 30.0, 40.0, 50.0])
    per_cycle, per_cycle_qf = [], []
    for w in w_s:
        T = 2 * math.pi / w
        tt = np.linspace(10 * T, 15 * T, 5 * 64 + 1)
        t0 = time.perf_counter()
        ts_sc, acc_sc, nfev, nev = scipy_stick_slip(
            iso, lambda t, w=w: -Z * w * w * math.sin(w * t), 15 * T, 1e-8, 1e-12, tt
        )
        el = time.perf_counter() - t0
        per_cycle.append(el / 15)
        t0 = time.perf_counter()
        tr = qf.simulate(iso, qf.harmonic_base(Z, w), 15 * T, fs_out=64 / T)
        per_cycle_qf.append((time.perf_counter() - t0) / 15)
        a_qf = np.interp(ts_sc, tr.t, tr.acc)
        dev = np.abs(a_qf - acc_sc).max() / np.abs(a_qf).max()
        print(
            f"omega {w:4.1f}: scipy {el:.3f} s ({nfev} RHS evaluations, {nev} events); "
            f"qzsfric {per_cycle_qf[-1] * 15 * 1e3:.2f} ms; absolute acceleration over cycles "
            f"11-15 differs by {dev:.1e} of its max"
        )
    om_all = qf.paper_omegas()
    t_scipy_sweep = float(np.sum(15 * np.interp(om_all, w_s, per_cycle)))
    t_qf_runs = float(np.sum(15 * np.interp(om_all, w_s, per_cycle_qf)))
    print(
        f"scipy sweep extrapolated: {t_scipy_sweep:.0f} s (qzsfric runs alike, extrapolated the "
        f"same way: {t_qf_runs:.3f} s)"
    )

    # Sweep: methods alternated within each repeat, errors against an rtol-1e-12 sweep.
    print("\n== paper sweep 3 -> 50 -> 3 rad/s, 0.1 rad/s, 15 cycles/step, Zhat = 0.055 ==")
    ref_sw = qf.stepped_sine(iso, Z, rtol=1e-12, atol=1e-16, method="dopri5")
    configs = [("auto", 1e-8), ("dopri5", 1e-8), ("auto", 1e-6), ("dopri5", 1e-6)]
    times: dict[tuple[str, float], list[float]] = {c: [] for c in configs}
    last = {}
    for _ in range(max(3, args.repeat)):
        for m, rt in configs:
            t0 = time.perf_counter()
            last[(m, rt)] = qf.stepped_sine(iso, Z, rtol=rt, method=m)
            times[(m, rt)].append(time.perf_counter() - t0)
    for m, rt in configs:
        sw, st = last[(m, rt)], last[(m, rt)].stats
        t_sw = float(np.median(times[(m, rt)]))
        e = np.abs(sw.X_max / ref_sw.X_max - 1.0)
        name = "auto (DOP853, DOPRI5 at events)" if m == "auto" else "dopri5"
        print(
            f"{name}, rtol {rt:g}: {t_sw:.3f} s per sweep (median; min "
            f"{min(times[(m, rt)]):.3f}), {st['accepted']} accepted + {st['rejected']} rejected "
            f"steps ({st['high_order']} DOP853), {st['events']} events; X_max vs rtol 1e-12: "
            f"max {e.max():.1e}, median {np.median(e):.1e}"
        )
    print("goal: <= 0.1 s per sweep")


if __name__ == "__main__":
    main()
