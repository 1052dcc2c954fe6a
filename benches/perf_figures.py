"""Scaling figures for docs/performance.md (not a test): writes PNGs into docs/_static/perf/.

1. FRF time against the number of harmonics H (odd orders 1..H, Table 1 isolator, Zhat =
   0.055, Omega in [0.02, 0.6], with and without Hill stability) and against the number of
   points (ds_max varied at H = 7).
2. Monte Carlo time against the number of runs (10 s each) and against the duration of one run
   (1 and 2 threads).
3. Peak memory (max RSS of a fresh interpreter above its RSS after the import) against the
   duration of one summary-mode run and of one full-trajectory run.

Each timing is the median of `--repeat` calls; all points of one figure are measured in the same
run. Run: python benches/perf_figures.py [--repeat 3] [--quick]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import qzsfric as qf  # noqa: E402

OUT = Path(__file__).resolve().parent.parent / "docs" / "_static" / "perf"
ISO = qf.Isolator.paper()
WN = ISO.omega_n


def med(f, repeat):
    ts = []
    out = None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = f()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts), out


def fig_frf(repeat, quick):
    hs = [1, 3, 5, 7, 11, 15] if quick else [1, 3, 5, 7, 11, 15, 21, 31]
    z, win = 0.055 * ISO.a, (0.02 * WN, 0.6 * WN)
    rows = []
    for h in hs:
        t1, r = med(lambda h=h: qf.frf(ISO, z, omega=win, harmonics=h), repeat)
        t0, _ = med(lambda h=h: qf.frf(ISO, z, omega=win, harmonics=h, stability=False), repeat)
        rows.append((h, t1, t0, len(r.omega)))
        print(f"H = {h:2d}: {t1 * 1e3:8.1f} ms with Hill, {t0 * 1e3:8.1f} ms without, "
              f"{len(r.omega)} points")  # fmt: skip
    pts = []
    for ds in [0.06, 0.03, 0.015, 0.0075] + ([] if quick else [0.00375]):
        opts = qf.ContinuationOptions(ds_max=ds, ds_initial=min(0.02, ds))
        t, r = med(lambda o=opts: qf.frf(ISO, z, omega=win, harmonics=7, options=o), repeat)
        pts.append((len(r.omega), t))
        print(f"ds_max = {ds}: {len(r.omega)} points, {t * 1e3:.1f} ms")
    fig, ax = plt.subplots(1, 2, figsize=(9, 3.6))
    ax[0].loglog([r[0] for r in rows], [r[1] for r in rows], "o-", label="with Hill")
    ax[0].loglog([r[0] for r in rows], [r[2] for r in rows], "s--", label="without Hill")
    ax[0].set_xlabel("highest harmonic H (odd orders)")
    ax[0].set_ylabel("FRF wall time [s]")
    ax[0].legend()
    ax[0].grid(True, which="both", alpha=0.3)
    ax[1].loglog([p[0] for p in pts], [p[1] for p in pts], "o-")
    ax[1].set_xlabel("points on the curve (H = 7, ds_max varied)")
    ax[1].set_ylabel("FRF wall time [s]")
    ax[1].grid(True, which="both", alpha=0.3)
    fig.suptitle("Multi-harmonic FRF, Table 1, Zhat = 0.055, Omega 0.02-0.6")
    fig.tight_layout()
    fig.savefig(OUT / "frf_scaling.png", dpi=110)
    plt.close(fig)


def fig_mc(repeat, quick):
    s0 = qf.g2_per_hz(0.1)
    runs = [1, 2, 4, 8] if quick else [1, 2, 4, 8, 16]
    res = {1: [], 2: []}
    for th in (1, 2):
        for n in runs:
            t, _ = med(
                lambda n=n, th=th: qf.monte_carlo(
                    ISO, n, s0, duration=10.0, progress=False, threads=th
                ),
                repeat,
            )
            res[th].append(t)
            print(f"MC {n} runs x 10 s, {th} thread(s): {t:.2f} s")
    durs = [2.5, 5.0, 10.0, 20.0] if quick else [2.5, 5.0, 10.0, 20.0, 40.0]
    dres = []
    for dur in durs:
        t, _ = med(
            lambda d=dur: qf.monte_carlo(ISO, 4, s0, duration=d, progress=False, threads=1),
            repeat,
        )
        dres.append(t)
        print(f"MC 4 runs x {dur} s, 1 thread: {t:.2f} s")
    fig, ax = plt.subplots(1, 2, figsize=(9, 3.6))
    for th, m in ((1, "o-"), (2, "s--")):
        ax[0].loglog(runs, res[th], m, label=f"{th} thread(s)")
    ax[0].set_xlabel("runs (10 s each)")
    ax[0].set_ylabel("wall time [s]")
    ax[0].legend()
    ax[0].grid(True, which="both", alpha=0.3)
    ax[1].loglog(durs, dres, "o-")
    ax[1].set_xlabel("duration of each run [s] (4 runs, 1 thread)")
    ax[1].set_ylabel("wall time [s]")
    ax[1].grid(True, which="both", alpha=0.3)
    fig.suptitle("Monte Carlo, Table 1, 10 N, 0.1 g^2/Hz, 5 kHz")
    fig.tight_layout()
    fig.savefig(OUT / "montecarlo_scaling.png", dpi=110)
    plt.close(fig)


# VmHWM (the peak RSS of this process's own address space, kB), not getrusage's ru_maxrss: on
# Linux ru_maxrss survives exec, so a child started by this (large) script would inherit the
# parent's high-water mark and hide every run smaller than it.
CHILD = """
import sys, qzsfric as qf
def hwm():
    with open("/proc/self/status") as f:
        return next(int(l.split()[1]) for l in f if l.startswith("VmHWM:"))
dur, summary = float(sys.argv[1]), sys.argv[2] == "1"
iso = qf.Isolator.paper()
base = hwm()
if dur > 0:
    exc = qf.white_noise(qf.g2_per_hz(0.1), (1.0, 500.0), dur, 5000.0, seed=0)
    te = (exc.acc.size - 1) / exc.fs
    r = qf.simulate(iso, exc, t_end=te, summary=summary)
print(base, hwm())
"""


def fig_memory(quick):
    durs = [10.0, 30.0, 100.0] if quick else [10.0, 30.0, 100.0, 300.0, 1000.0]
    env = dict(os.environ)
    out = {}
    bases = []
    for summary in ("1", "0"):
        out[summary] = []
        for dur in durs:
            r = subprocess.run(
                [sys.executable, "-c", CHILD, str(dur), summary],
                capture_output=True,
                text=True,
                env=env,
                check=True,
            )
            # the peak is a high-water mark: plot the run's peak above the one right after the
            # import
            base, peak = (int(v) for v in r.stdout.split())
            out[summary].append(max(peak - base, 0) / 1024)
            bases.append(base / 1024)
            kind = "summary" if summary == "1" else "trajectory"
            print(f"{kind} {dur} s: peak {peak / 1024:.1f} MB, {(peak - base) / 1024:.1f} MB above "
                  f"the import ({base / 1024:.1f} MB)")  # fmt: skip
    fig, ax = plt.subplots(figsize=(5, 3.6))
    ax.semilogx(durs, out["1"], "o-", label="summary=True (record only)")
    ax.semilogx(durs, out["0"], "s--", label="full trajectory at 5 kHz")
    ax.set_xlabel("duration of the run [s]")
    ax.set_ylabel("peak RSS above the import [MB]")
    ax.legend()
    ax.grid(True, which="both", alpha=0.3)
    ax.set_title(f"Memory of one random run (import: {min(bases):.0f} MB)")
    fig.tight_layout()
    fig.savefig(OUT / "memory.png", dpi=110)
    plt.close(fig)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--only", default="frf,mc,memory")
    args = ap.parse_args()
    OUT.mkdir(parents=True, exist_ok=True)
    print(f"cpus: {os.cpu_count()}, load average: {os.getloadavg()}")
    only = args.only.split(",")
    if "frf" in only:
        fig_frf(args.repeat, args.quick)
    if "mc" in only:
        fig_mc(args.repeat, args.quick)
    if "memory" in only:
        fig_memory(args.quick)
    print(f"figures in {OUT}; load average: {os.getloadavg()}")


if __name__ == "__main__":
    main()
