"""Benchmark (not a test): a 40 x 40 design map, slip force 5..30 N x Zhat 0.015..0.065 (the
branches pass through both folds), every metric, over the Table 1 window Omega = 0.02 .. 0.4:

* ``qf.design_map`` on all cores (2 here) and on one thread (``threads=1``),
* the same map on a pool of 2 worker processes (``executor=ProcessPoolExecutor(2)``, each
  chunk single-threaded): the control for the thread speed-up. Processes share no lock, no
  allocator and no GIL, so if the threads scale worse than the processes the cause is inside
  the process; if both scale alike the machine did not give the second core,
* the CPU time of the process during the all-cores map over its wall time: the cores the
  process actually obtained (2.0 on a quiet 2-core machine),
* the same map built by calling ``qf.frf(...).metrics()`` in a Python loop (one core),
* with ``gradients=True`` on all cores (the implicit-function sensitivities);
* a ``--mhb`` x ``--mhb`` map at ``harmonics=5`` (all cores and one thread) against the loop
  over ``qf.frf(..., harmonics=5).metrics()`` (entries checked bit for bit);
* one optimisation of slip force and damping (worst-case peak over Zhat 0.035 .. 0.055,
  slip force >= 1.05 m g): SLSQP with the sensitivities vs scipy's differential_evolution.

All in one run, medians of ``--repeat`` runs; reported as times and ratios. The loop's metrics
are checked equal (bit for bit) to the map's.

Run: python benches/bench_design.py [--repeat N] [--n 40] [--mhb 6]
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import os
import statistics
import time

import numpy as np
import qzsfric as qf


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--n", type=int, default=40)
    ap.add_argument("--mhb", type=int, default=6, help="side of the H = 5 map (0: skip)")
    args = ap.parse_args()
    load0 = os.getloadavg()
    iso = qf.Isolator.paper()
    wn = iso.omega_n
    window = (0.02 * wn, 0.4 * wn)
    sf = np.linspace(5.0, 30.0, args.n)
    zh = np.linspace(0.015, 0.065, args.n)

    def run_map(threads: int | None, gradients: bool = False, executor=None):
        return qf.design_map(
            iso,
            vary={"slip_force": sf},
            Zhat=zh,
            omega=window,
            progress=False,
            threads=threads,
            gradients=gradients,
            executor=executor,
            chunk_size=max(1, args.n * args.n // 16) if executor is not None else None,
        )

    def run_loop():
        out = np.empty((len(sf), len(zh)))
        for i, f in enumerate(sf):
            d = iso.replace(slip_force=float(f))
            for j, z in enumerate(zh):
                out[i, j] = qf.frf(d, float(z) * d.a, window, warn=False).metrics()["peak_T_abs"]
        return out

    def med(fn, repeat):
        """(median wall time, result, median CPU time of this process) of ``repeat`` runs."""
        ts, cs = [], []
        res = None
        for _ in range(repeat):
            t0, c0 = time.perf_counter(), time.process_time()
            res = fn()
            ts.append(time.perf_counter() - t0)
            cs.append(time.process_time() - c0)
        return statistics.median(ts), res, statistics.median(cs)

    pool = cf.ProcessPoolExecutor(2)
    run_map(None)  # warm-up
    run_map(1, executor=pool)  # starts the workers
    # alternate the three variants so that a change of the machine's load hits all alike
    t = {"all": [], "one": [], "proc": []}
    cores, cpu_one = [], []
    for _ in range(args.repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        ds = run_map(None)
        t["all"].append(time.perf_counter() - t0)
        cores.append((time.process_time() - c0) / t["all"][-1])
        t0, c0 = time.perf_counter(), time.process_time()
        ds1 = run_map(1)
        t["one"].append(time.perf_counter() - t0)
        cpu_one.append(time.process_time() - c0)
        t0 = time.perf_counter()
        dsp = run_map(1, executor=pool)
        t["proc"].append(time.perf_counter() - t0)
    pool.shutdown()
    t_all, t_one, t_proc = (statistics.median(t[k]) for k in ("all", "one", "proc"))
    t_loop, loop, c_loop = med(run_loop, max(1, args.repeat // 2))
    t_grad, _, _ = med(lambda: run_map(None, True), 1)
    c_one = statistics.median(cpu_one)
    same = (
        np.array_equal(ds["peak_T_abs"].values, loop, equal_nan=True)
        and ds.equals(ds1)
        and ds.equals(dsp)
    )
    n = args.n * args.n
    print(f"{args.n} x {args.n} map ({n} frequency responses), {os.cpu_count()} cores")
    print(f"load average before/after: {load0} / {os.getloadavg()}")
    print(f"design_map, all cores : {t_all:.3f} s ({1e3 * t_all / n:.2f} ms per entry)")
    print(f"design_map, 1 thread  : {t_one:.3f} s  -> second core speed-up {t_one / t_all:.2f}x")
    print(f"design_map, 2 procs   : {t_proc:.3f} s  -> process-pool speed-up {t_one / t_proc:.2f}x")
    print(
        f"cores obtained by the all-cores map (CPU time / wall): "
        f"median {statistics.median(cores):.2f} (runs {', '.join(f'{c:.2f}' for c in cores)})"
    )
    print(f"qf.frf loop (Python)  : {t_loop:.3f} s  -> map is {t_loop / t_all:.2f}x faster")
    print(
        f"CPU time (robust on a shared machine): 1-thread map {c_one:.3f} s "
        f"({1e3 * c_one / n:.2f} ms per entry), loop {c_loop:.3f} s -> {c_loop / c_one:.2f}x"
    )
    print(f"design_map, gradients : {t_grad:.3f} s  ({t_grad / t_all:.2f}x the plain map)")
    print(f"entries identical to the loop and across thread counts: {same}")

    if args.mhb > 0:  # the multi-harmonic map (H = 5, odd orders) against the loop
        sf5 = np.linspace(5.0, 30.0, args.mhb)
        zh5 = np.linspace(0.015, 0.065, args.mhb)

        def map5(threads: int | None):
            return qf.design_map(
                iso,
                vary={"slip_force": sf5},
                Zhat=zh5,
                omega=window,
                harmonics=5,
                progress=False,
                threads=threads,
            )

        def loop5():
            out = {}
            for f in sf5:
                d = iso.replace(slip_force=float(f))
                for z in zh5:
                    out[(f, z)] = qf.frf(d, float(z) * d.a, window, harmonics=5, warn=False)
            return {k: r.metrics() for k, r in out.items()}

        t5 = {"all": [], "one": []}
        c5 = []
        for _ in range(max(1, args.repeat // 2)):
            t0 = time.perf_counter()
            ds5 = map5(None)
            t5["all"].append(time.perf_counter() - t0)
            t0, c0 = time.perf_counter(), time.process_time()
            map5(1)
            t5["one"].append(time.perf_counter() - t0)
            c5.append(time.process_time() - c0)
        t5_all, t5_one = (statistics.median(t5[k]) for k in ("all", "one"))
        t5_loop, lp, c5_loop = med(loop5, 1)
        c5_one = statistics.median(c5)
        same5 = all(
            (ds5[m].sel(slip_force=f, Zhat=z).item() == v)
            or (np.isnan(v) and np.isnan(ds5[m].sel(slip_force=f, Zhat=z).item()))
            for (f, z), mm in lp.items()
            for m, v in mm.items()
        )
        n5 = args.mhb * args.mhb
        print(
            f"H = 5 map {args.mhb} x {args.mhb}, all cores: {t5_all:.3f} s "
            f"({t5_all / n5:.3f} s per entry)"
        )
        print(f"H = 5 map, 1 thread     : {t5_one:.3f} s -> second core {t5_one / t5_all:.2f}x")
        print(
            f"H = 5 qf.frf loop       : {t5_loop:.3f} s "
            f"-> 1-thread map {t5_loop / t5_one:.2f}x faster"
        )
        print(
            f"H = 5 CPU time: 1-thread map {c5_one:.3f} s ({1e3 * c5_one / n5:.1f} ms per "
            f"entry), loop {c5_loop:.3f} s -> {c5_loop / c5_one:.2f}x"
        )
        print(f"H = 5 entries identical to the loop: {same5}")

    # one optimisation of slip force and damping over an amplitude range: SLSQP with the
    # implicit-function gradients against scipy's derivative-free global search, same objective
    bounds = {"slip_force": (5.0, 30.0), "zeta": (0.001, 0.015)}
    exc = {"Zhat": (0.035, 0.055)}
    cons = {"slip_force_over_deadweight": 1.05}
    for method in ("slsqp", "global"):
        t0 = time.perf_counter()
        res = qf.optimize_design(
            iso,
            bounds=bounds,
            excitation=exc,
            constraints=cons,
            n_amplitudes=3,
            method=method,
            maxiter=30,
        )
        dt = time.perf_counter() - t0
        x = ", ".join(f"{k} = {v:.4g}" for k, v in res.x.items())
        print(
            f"optimize_design {method:6s}: worst-case peak {res.fun:.5f} at {x}; "
            f"{len(res.history)} designs evaluated (x 3 amplitudes), {dt:.2f} s; {res.message}"
        )


if __name__ == "__main__":
    main()
