"""Bit-for-bit regression check of qzsfric outputs across a refactor.

Usage (with the qzsfric to check first on PYTHONPATH)::

    python3 tools/bitcheck.py record DIR     # save every output of a fixed set of cases
    python3 tools/bitcheck.py compare DIR    # rerun them, compare bit for bit with DIR
    python3 tools/bitcheck.py list           # the case names

``record`` on the reference build (e.g. PYTHONPATH pointing at a checkout of main), ``compare``
on the refactored one. Every array, number and string reachable from a result (dataclass
fields, dicts, lists, the integrator statistics) is flattened to a named array and compared
with its dtype, its shape and its bytes (so -0.0 against 0.0 or two different NaN payloads
count as a difference). ``compare`` exits 1 and names each differing entry. ``-k WORD`` keeps
only the cases whose name contains WORD.

The cases cover the time integrator (harmonic, white-noise and sampled bases; with and without
friction; stuck throughout and slipping; methods auto, dopri5 and dop853; trajectories with
and without fs_out, event logs, summaries), the stepped-sine sweep, simulate_many, a small
Monte Carlo campaign and the harmonic-balance FRF with 1 and 7 harmonics.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np


def _flatten(obj: Any, prefix: str, out: dict[str, np.ndarray], depth: int = 0) -> None:
    if depth > 8:
        out[prefix] = np.array(repr(obj))
        return
    if obj is None:
        out[prefix] = np.array("None")
    elif isinstance(obj, np.ndarray):
        out[prefix] = obj if obj.dtype != object else np.array(repr(obj.tolist()))
    elif isinstance(obj, (bool, int, float, complex, str, np.generic)):
        out[prefix] = np.array(obj)
    elif isinstance(obj, dict):
        for k in sorted(obj, key=str):
            _flatten(obj[k], f"{prefix}.{k}", out, depth + 1)
    elif isinstance(obj, (list, tuple)):
        if all(isinstance(v, (bool, int, float)) for v in obj):
            out[prefix] = np.array(obj)
        else:
            out[prefix + ".len"] = np.array(len(obj))
            for i, v in enumerate(obj):
                _flatten(v, f"{prefix}[{i}]", out, depth + 1)
    elif dataclasses.is_dataclass(obj):
        for f in dataclasses.fields(obj):
            if f.name == "iso":  # the input isolator, not an output
                continue
            _flatten(getattr(obj, f.name), f"{prefix}.{f.name}", out, depth + 1)
    elif hasattr(obj, "__dict__") and vars(obj):
        _flatten(dict(vars(obj)), prefix, out, depth + 1)
    else:
        names = [n for n in dir(obj) if not n.startswith("_")]
        vals = {}
        for n in names:
            v = getattr(obj, n)
            if not callable(v):
                vals[n] = v
        if vals:
            _flatten(vals, prefix, out, depth + 1)
        else:
            out[prefix] = np.array(repr(obj))


def _cases(qf: Any) -> dict[str, Callable[[], Any]]:
    iso = qf.Isolator.paper()
    free = iso.without_friction()
    lin = iso.linear()
    wn = iso.omega_n
    a = iso.a
    stiff = iso.replace(slip_force=1e3)  # stays stuck at this amplitude
    hb = qf.harmonic_base
    cases: dict[str, Callable[[], Any]] = {}

    for meth in ("auto", "dopri5", "dop853"):
        cases[f"sim_harm_slip_{meth}"] = lambda m=meth: qf.simulate(
            iso, hb(0.055 * a, 0.155 * wn), 1.5, method=m
        )
        cases[f"sim_harm_slip_fsout_events_{meth}"] = lambda m=meth: qf.simulate(
            iso, hb(0.055 * a, 0.3 * wn), 1.0, fs_out=2000.0, method=m, log_events=True
        )
        cases[f"sim_harm_stuck_{meth}"] = lambda m=meth: qf.simulate(
            stiff, hb(0.055 * a, 0.155 * wn), 1.5, method=m
        )
        cases[f"sim_harm_free_{meth}"] = lambda m=meth: qf.simulate(
            free, hb(0.035 * a, 0.2 * wn), 1.5, method=m
        )
        cases[f"sim_harm_linear_{meth}"] = lambda m=meth: qf.simulate(
            lin, hb(0.035 * a, 0.9 * wn), 1.0, method=m, rtol=1e-10
        )
        cases[f"sim_harm_summary_{meth}"] = lambda m=meth: qf.simulate(
            iso, hb(0.055 * a, 0.18 * wn), 3.0, method=m, summary=True, t_stat=1.0
        )
        cases[f"sim_harm_initial_{meth}"] = lambda m=meth: qf.simulate(
            iso, hb(0.02 * a, 0.5 * wn), 0.8, method=m, initial=(0.01, 0.3, 0.0), rtol=1e-6
        )

    # Slow forcing of a stiff-ish monotone spring: the DOP853 stability cap binds.
    slow = qf.Isolator(
        m=1.0, kv=16384.0, kh=16384.0, a=0.0625, L0=0.1125, slip_force=math.inf, zeta=0.02
    )
    slow_f = slow.replace(slip_force=0.5)
    for meth in ("auto", "dopri5"):
        cases[f"sim_slow_stiff_{meth}"] = lambda m=meth: qf.simulate(
            slow, hb(0.003125, 1.28), 30.0, fs_out=20.0, method=m, rtol=1e-10, atol=3e-15
        )
        cases[f"sim_slow_stiff_friction_{meth}"] = lambda m=meth: qf.simulate(
            slow_f, hb(0.01, 10.0), 6.0, method=m, log_events=True
        )

    noise = qf.white_noise(qf.g2_per_hz(0.1), (1.0, 500.0), 2.0, 5000.0, seed=3)
    cases["sim_noise"] = lambda: qf.simulate(iso, noise, 1.9)
    cases["sim_noise_fsout_events"] = lambda: qf.simulate(
        iso, noise, 1.9, fs_out=1000.0, log_events=True
    )
    cases["sim_noise_free"] = lambda: qf.simulate(free, noise, 1.9)
    cases["sim_noise_summary"] = lambda: qf.simulate(iso, noise, 1.9, summary=True, t_stat=0.5)
    cases["sim_noise_dopri5"] = lambda: qf.simulate(iso, noise, 1.0, method="dopri5")

    t = np.arange(4000) / 4000.0
    acc = 30.0 * np.sin(2 * math.pi * 3.5 * t) + 5.0 * np.sin(2 * math.pi * 41.0 * t**2)
    sampled = qf.sampled_base(acc, 4000.0)
    cases["sim_sampled"] = lambda: qf.simulate(iso, sampled, 0.99, log_events=True)
    cases["sim_sampled_summary"] = lambda: qf.simulate(iso, sampled, 0.99, summary=True)
    cases["sim_sampled_stuck"] = lambda: qf.simulate(stiff, sampled, 0.99)

    om = np.linspace(0.05, 0.4, 12) * wn
    om = np.concatenate([om, om[::-1]])
    cases["sweep_auto"] = lambda: qf.stepped_sine(iso, 0.055 * a, om, 6, 3)
    cases["sweep_dopri5"] = lambda: qf.stepped_sine(iso, 0.055 * a, om, 4, 2, method="dopri5")
    cases["sweep_converged_history"] = lambda: qf.stepped_sine(
        iso, 0.035 * a, om[:6], 4, 2, until_converged=True, max_cycles=40, history_per_cycle=16
    )
    cases["sweep_paper_coarse"] = lambda: qf.stepped_sine(iso, 0.055 * a, qf.paper_omegas(step=4.0))

    recs = [
        qf.white_noise(qf.g2_per_hz(0.1), (1.0, 500.0), 1.0, 5000.0, seed=0, run=i)
        for i in range(5)
    ]
    cases["many_noise"] = lambda: qf.simulate_many(iso, recs, 0.9, threads=2, lanes=2)
    cases["many_noise_summary"] = lambda: qf.simulate_many(iso, recs, 0.9, summary=True)
    harms = [hb(0.055 * a, f * wn) for f in (0.12, 0.16, 0.25, 0.4)]
    cases["many_harm_summary"] = lambda: qf.simulate_many(iso, harms, 1.0, summary=True)
    cases["many_harm_traj_dopri5"] = lambda: qf.simulate_many(
        iso, harms, 0.6, fs_out=500.0, method="dopri5"
    )
    cases["monte_carlo"] = lambda: qf.monte_carlo(
        iso, 3, qf.g2_per_hz(0.1), duration=2.0, seed=1, progress=False, transient=0.2
    )

    cases["frf_h1"] = lambda: qf.frf(iso, 0.055 * a, (0.02 * wn, 0.4 * wn))
    cases["frf_h1_035"] = lambda: qf.frf(iso, 0.035 * a, (0.02 * wn, 0.4 * wn))
    cases["frf_h1_free"] = lambda: qf.frf(free, 0.035 * a, (0.05 * wn, 0.6 * wn))
    cases["frf_h7"] = lambda: qf.frf(iso, 0.055 * a, (0.02 * wn, 0.4 * wn), harmonics=7)
    cases["frf_h7_full"] = lambda: qf.frf(
        iso, 0.035 * a, (0.05 * wn, 0.4 * wn), harmonics=7, full_harmonics=True
    )
    return cases


def _run(qf: Any, only: str | None) -> dict[str, dict[str, np.ndarray]]:
    res = {}
    for name, fn in _cases(qf).items():
        if only and only not in name:
            continue
        t0 = time.perf_counter()
        out: dict[str, np.ndarray] = {}
        _flatten(fn(), name, out)
        res[name] = out
        print(f"  {name}: {len(out)} entries, {time.perf_counter() - t0:.2f} s", flush=True)
    return res


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    a, b = np.asarray(a), np.asarray(b)
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("action", choices=["record", "compare", "list"])
    p.add_argument("dir", nargs="?", type=Path)
    p.add_argument("-k", dest="only", default=None, help="only cases whose name contains this")
    args = p.parse_args(argv)
    import qzsfric as qf

    if args.action == "list":
        print("\n".join(_cases(qf)))
        return 0
    if args.dir is None:
        p.error("DIR is required")
    print(f"qzsfric from {Path(qf.__file__).parent}")
    res = _run(qf, args.only)
    if args.action == "record":
        args.dir.mkdir(parents=True, exist_ok=True)
        for name, out in res.items():
            np.savez(args.dir / f"{name}.npz", **out)
        print(f"recorded {len(res)} cases, {sum(map(len, res.values()))} entries in {args.dir}")
        return 0
    bad = 0
    n_entries = 0
    for name, out in res.items():
        path = args.dir / f"{name}.npz"
        if not path.exists():
            print(f"MISSING reference {path}")
            bad += 1
            continue
        with np.load(path) as ref:
            keys = set(ref.files)
            for k in sorted(keys ^ set(out)):
                print(f"DIFF {k}: present on one side only")
                bad += 1
            for k in sorted(keys & set(out)):
                n_entries += 1
                if not _same(ref[k], out[k]):
                    r, o = np.asarray(ref[k]), np.asarray(out[k])
                    msg = f"{r.dtype}{r.shape} vs {o.dtype}{o.shape}"
                    if r.shape == o.shape and r.dtype.kind == "f" and o.dtype.kind == "f":
                        d = np.abs(r - o)
                        msg += f", max |diff| {np.nanmax(d) if d.size else 0:.3g}"
                    print(f"DIFF {k}: {msg}")
                    bad += 1
    verdict = "IDENTICAL" if bad == 0 else f"{bad} DIFFERENCES"
    print(f"{verdict}: {len(res)} cases, {n_entries} entries compared bit for bit")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
