"""Benchmark (not a test): Monte Carlo thread scaling, 1 against 2 threads, alternated.

16 runs of 100 s (Table 1 isolator, 10 N, 0.1 g^2/Hz, 1-500 Hz, 5 kHz), noise synthesis,
integration and Welch PSD, ``qf.monte_carlo(..., threads=T)``; the two configurations alternate
so that both see the same machine load. Reports medians, the spread (min-max) of the ratio of
each alternated pair, the CPU time of the process and the load average before and after (on a
shared machine the second vCPU's share varies from minute to minute: read the pair ratios).

With ``--processes`` it also measures, in each repeat, what the machine itself allows: two
separate one-thread processes of runs/2 runs each started together, against one such process
alone. Their ratio 2 T(one alone) / T(two together) is the speed-up two fully independent
workers get on this machine, with no shared memory, pool or synchronisation at all: the ceiling
that any threading of one process can reach.

Run: python benches/bench_mc_scaling.py [--repeat 5] [--runs 16] [--duration 100] [--processes]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time

import qzsfric as qf


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--runs", type=int, default=16)
    ap.add_argument("--duration", type=float, default=100.0)
    ap.add_argument(
        "--processes",
        action="store_true",
        help="also time two independent one-thread processes against one alone",
    )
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
    ceiling = []
    for _ in range(args.repeat):
        for th in (1, 2):
            c0, t0 = time.process_time(), time.perf_counter()
            run(th)
            wall[th].append(time.perf_counter() - t0)
            cpu[th].append(time.process_time() - c0)
        if args.processes:
            # in the same repeat, so that both speed-ups see the same machine
            ceiling.append(2 * launch(args, 1) / launch(args, 2))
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
    if args.processes:
        share = [a / b for a, b in zip(pairs, ceiling, strict=True)]
        print(
            f"two independent one-thread processes ({max(args.runs // 2, 1)} runs each) against "
            f"one alone, 2 T(alone) / T(together): median {statistics.median(ceiling):.2f} "
            f"(spread {min(ceiling):.2f}-{max(ceiling):.2f})"
        )
        print(
            f"thread speed-up / process speed-up of the same repeat: median "
            f"{statistics.median(share):.2f} (spread {min(share):.2f}-{max(share):.2f})"
        )
    print(f"load average after: {os.getloadavg()}")


_CHILD = """
import sys, time, qzsfric as qf
runs, duration = int(sys.argv[1]), float(sys.argv[2])
iso, s0 = qf.Isolator.paper(), qf.g2_per_hz(0.1)
qf.monte_carlo(iso, 2, s0, duration=1.0, progress=False, threads=1)  # warm-up
sys.stdout.write("ready\\n"); sys.stdout.flush(); sys.stdin.readline()
t0 = time.perf_counter()
qf.monte_carlo(iso, runs, s0, duration=duration, progress=False, threads=1)
print(time.perf_counter() - t0)
"""


def launch(args, n):
    """Wall time of n one-thread processes of runs/2 runs each started together (all imported
    and warmed up before the clock starts; each times only its campaign)."""
    half = max(args.runs // 2, 1)
    ps = [
        subprocess.Popen(
            [sys.executable, "-c", _CHILD, str(half), str(args.duration)],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
        )
        for _ in range(n)
    ]
    for p in ps:
        assert p.stdout.readline().strip() == "ready"
    t0 = time.perf_counter()
    for p in ps:
        p.stdin.write("go\n")
        p.stdin.flush()
    for p in ps:
        p.communicate()
    return time.perf_counter() - t0


if __name__ == "__main__":
    main()
