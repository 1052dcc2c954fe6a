"""Monte Carlo throughput, thread scaling and memory (not a test).

    python benches/bench_montecarlo.py [--quick]

* throughput: simulated seconds per wall second per core (Table 1 isolator, slip force 10 N,
  white noise 1-500 Hz, S0 = 0.1 g^2/Hz, fs = 5 kHz);
* the same with one run at a time per thread (lanes=1) against the default 4 runs interleaved
  per thread (goal: better than one run at a time);
* speed-up of 2 threads over 1 on 16 runs of 100 s (goal >= 1.9);
* peak RSS of a 1-hour PSD-only run, measured in a fresh subprocess (goal < 50 MB), against the
  RSS of the same interpreter with qzsfric imported and nothing run.
Timings are medians of repeats; the machine is shared, so the ratio is the number to read.
"""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
import time

import qzsfric as qf

S0 = qf.g2_per_hz(0.1)
ISO = qf.Isolator.paper()


def timed(fn, repeat):
    ts = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts)


# Peak RSS from /proc/self/status VmHWM: it starts afresh at exec, unlike ru_maxrss, which a
# child inherits from a large parent across fork.
_RSS = """
import sys, qzsfric as qf
if sys.argv[1] == "run":
    qf.monte_carlo(qf.Isolator.paper(), 1, qf.g2_per_hz(0.1), duration=3600.0, progress=False)
hwm = [line for line in open("/proc/self/status") if line.startswith("VmHWM")][0]
print(float(hwm.split()[1]) / 1024)
"""


def main() -> None:
    quick = "--quick" in sys.argv
    runs, dur = (4, 25.0) if quick else (16, 100.0)
    rep = 1 if quick else 5
    cores = os.cpu_count()
    print(f"cores: {cores}; {runs} runs of {dur:g} s; median of {rep}")
    # The configurations alternate within each repeat, so that slow drifts of a shared machine
    # hit them alike; medians over the repeats.
    configs = {
        "alone": dict(threads=1, lanes=1),
        "t1": dict(threads=1),
        "t2": dict(threads=2),
    }
    ts: dict[str, list[float]] = {k: [] for k in configs}
    for _ in range(rep):
        for k, kw in configs.items():
            ts[k].append(
                timed(
                    lambda kw=kw: qf.monte_carlo(ISO, runs, S0, duration=dur, progress=False, **kw),
                    1,
                )
            )
    t1_alone, t1, t2 = (statistics.median(ts[k]) for k in ("alone", "t1", "t2"))
    # Noise from other tenants only ever adds time: the minima are the other robust estimate.
    m_alone, m1, m2 = (min(ts[k]) for k in ("alone", "t1", "t2"))
    print(
        f"minima: one at a time {m_alone:.3f} s, interleaved {m1:.3f} s "
        f"({m_alone / m1:.2f}x), 2 threads {m2:.3f} s (speed-up {m1 / m2:.2f})"
    )
    sim = runs * dur
    print(
        f"1 thread, one run at a time (lanes=1): {t1_alone:7.3f} s  -> "
        f"{sim / t1_alone:8.0f} simulated s per wall s per core"
    )
    print(
        f"1 thread, 4 runs interleaved (default): {t1:7.3f} s  -> {sim / t1:8.0f} simulated s "
        f"per wall s per core ({t1 / runs * 1e3:.1f} ms per {dur:g} s run); "
        f"{t1_alone / t1:.2f}x one run at a time"
    )
    print(f"2 threads: {t2:7.3f} s  -> speed-up {t1 / t2:.2f} (goal >= 1.9)")
    mc = qf.monte_carlo(ISO, 1, S0, duration=dur, threads=1, progress=False)
    steps = int(mc.accepted_steps[0])
    print(
        f"accepted steps per {dur:g} s run: {steps} -> {t1 / runs / steps * 1e9:.0f} ns per step "
        "(noise synthesis, integration, events, Welch)"
    )
    if not quick:
        base = float(
            subprocess.run(
                [sys.executable, "-c", _RSS, "idle"], capture_output=True, text=True, check=True
            ).stdout
        )
        t0 = time.perf_counter()
        peak = float(
            subprocess.run(
                [sys.executable, "-c", _RSS, "run"], capture_output=True, text=True, check=True
            ).stdout
        )
        t_h = time.perf_counter() - t0
        print(
            f"1-hour PSD-only run: peak RSS {peak:.1f} MB (interpreter + qzsfric idle: "
            f"{base:.1f} MB, so the run adds {peak - base:.1f} MB; goal < 50 MB), {t_h:.1f} s wall"
        )


if __name__ == "__main__":
    main()
