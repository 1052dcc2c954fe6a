"""Robustness scan of the frequency response over random designs (not a test).

Usage (with the qzsfric to check on PYTHONPATH)::

    python3 tools/frf_scan.py [--seeds 0-9] [--count 400]

Each design: m = 1 kg, a = 0.08 m, kv 6.3-63 kN/m, L0/a 1-2.5, kh up to the monotone limit (at
most 10 kv), zeta 0.001-0.3, slip force 0.3-50 N (kv, zeta and the slip force log-uniform); 40 %
carry the payload's weight m g through the contact (slip force then at least 1.02 m g); Zhat
0.003-0.2 (log-uniform); H = 1, 3, 5 or 7 (the full harmonic set where the payload is carried);
Omega 0.05-3. Prints, per seed, how many branches ended with each status and how many corners
the continuation crossed without a kink hook (``corner`` special points), and every branch that
did not complete or took more than 2 s, with its design. A corner counts as located where the
engine placed it by bisection on the slip phases per cycle (``refined``).
"""

from __future__ import annotations

import argparse
import collections
import math
import time
import warnings

import numpy as np
import qzsfric as qf


def design(rng: np.random.Generator) -> tuple[qf.Isolator, float, int, bool]:
    a = 0.08
    kv = 2e4 * 10 ** rng.uniform(-0.5, 0.5)
    L0 = a * rng.uniform(1.0, 2.5)
    kh = min(kv / max(L0 / a - 1.0, 1e-9) * rng.uniform(0.0, 1.0), 10 * kv)
    zeta = 10 ** rng.uniform(-3, -0.5)
    sf = 10 ** rng.uniform(-0.5, 1.7)
    iso = qf.Isolator(m=1.0, kv=kv, kh=kh, a=a, L0=L0, slip_force=sf, zeta=zeta)
    payload = bool(rng.uniform() < 0.4)
    if payload:
        if sf <= 9.81 * 1.02:
            iso = iso.replace(slip_force=9.81 * rng.uniform(1.02, 3.0))
        iso = iso.with_deadweight(g=9.81)
    zhat = 10 ** rng.uniform(-2.5, -0.7)
    h = int(rng.choice([1, 3, 5, 7]))
    return iso, zhat, h, payload


def scan(seed: int, count: int) -> collections.Counter[str]:
    rng = np.random.default_rng(seed)
    counts: collections.Counter[str] = collections.Counter()
    for k in range(count):
        iso, zhat, h, payload = design(rng)
        wn = iso.omega_n if iso.omega_n > 0 else math.sqrt(iso.kv / iso.m)
        full = payload and h > 1
        t0 = time.perf_counter()
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                r = qf.frf(
                    iso, zhat * iso.a, omega=(0.05 * wn, 3 * wn), harmonics=h, full_harmonics=full
                )
            status, msg = r.status, r.message
            corners = [sp for sp in r.special if sp.kind == "corner"]
            counts["corner special points"] += len(corners)
            counts["corners located"] += sum(sp.refined for sp in corners)
        except Exception as exc:  # noqa: BLE001 - a scan reports every kind of failure
            status, msg = type(exc).__name__, str(exc)
        dt = time.perf_counter() - t0
        counts[status] += 1
        if status != "complete" or dt > 2.0:
            print(f"  seed {seed} #{k}: {status} in {dt:.2f} s, {iso!r}, Zhat {zhat:.4g}, H {h}")
            print(f"    {msg[:200]}")
    return counts


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", default="0-9", help="a range a-b or one seed")
    ap.add_argument("--count", type=int, default=400, help="designs per seed")
    args = ap.parse_args()
    lo, _, hi = args.seeds.partition("-")
    total: collections.Counter[str] = collections.Counter()
    t0 = time.perf_counter()
    for seed in range(int(lo), int(hi or lo) + 1):
        c = scan(seed, args.count)
        print(f"seed {seed}: {dict(c)}")
        total.update(c)
    print(f"all: {dict(total)} in {time.perf_counter() - t0:.1f} s")


if __name__ == "__main__":
    main()
