"""Benchmark (not a test): Monte Carlo thread scaling, 1 against 2 threads, alternated.

16 runs of 100 s (Table 1 isolator, 10 N, 0.1 g^2/Hz, 1-500 Hz, 5 kHz), noise synthesis,
integration and Welch PSD, ``qf.monte_carlo(..., threads=T)``; the two configurations alternate
so that both see the same machine load. Reports medians, the spread (min-max) of the ratio of
each alternated pair, the CPU time of the process and the load average before and after (on a
shared machine the second vCPU's share varies from minute to minute: read the pair ratios).

Run: python benches/bench_mc_scaling.py [--repeat 5] [--runs 16] [--duration 100]
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import qzsfric as qf


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--runs", type=int, default=16)
    ap.add_argument("--duration", type=float, default=100.0)
    args = ap.parse_args()
    iso = qf.Isolator.paper()
    s0 = qf.g2_per_hz(0.1)
    print(f"cpus: {os.cpu_count()}, load average before: {os.getloadavg()}")

    def run(th):
        return qf.monte_carlo(
            iso, args.runs, s0, duration=args.duration, progress=False, threads=th
        )

    run(2)  # warm-up
    wall = {1: [], 2: []}
    cpu = {1: [], 2: []}
    for _ in range(args.repeat):
        for th in (1, 2):
            c0, t0 = time.process_time(), time.perf_counter()
            run(th)
            wall[th].append(time.perf_counter() - t0)
            cpu[th].append(time.process_time() - c0)
    pairs = [a / b for a, b in zip(wall[1], wall[2], strict=True)]
    for th in (1, 2):
        print(
            f"{th} thread(s): median {statistics.median(wall[th]):.2f} s wall "
            f"(min {min(wall[th]):.2f}, max {max(wall[th]):.2f}), "
            f"median CPU {statistics.median(cpu[th]):.2f} s"
        )
    print(
        f"speed-up 2 threads over 1: median of pair ratios {statistics.median(pairs):.2f} "
        f"(spread {min(pairs):.2f}-{max(pairs):.2f}); ratio of medians "
        f"{statistics.median(wall[1]) / statistics.median(wall[2]):.2f}"
    )
    print(f"load average after: {os.getloadavg()}")


if __name__ == "__main__":
    main()
