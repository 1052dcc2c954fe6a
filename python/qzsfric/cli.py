"""Command line: ``qzsfric element --out DIR`` (more subcommands as the library grows)."""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from .element import fourier_coefficients, hysteresis_loop, slip_offset, transition_angle
from .isolator import Isolator


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit code 2, no traceback
        self.exit(2, f"qzsfric: error: {message}\n")


def _isolator_options(p: argparse.ArgumentParser) -> None:
    d = Isolator.paper()
    g = p.add_argument_group("isolator (defaults: Table 1 of the paper)")
    g.add_argument("--m", type=float, default=d.m, help="mass [kg] (default %(default)s)")
    g.add_argument(
        "--kv", type=float, default=d.kv, help="vertical stiffness [N/m] (default %(default)s)"
    )
    g.add_argument(
        "--kh", type=float, default=d.kh, help="horizontal stiffness [N/m] (default %(default)s)"
    )
    g.add_argument(
        "--a",
        type=float,
        default=d.a,
        help="horizontal spring length at equilibrium [m] (default %(default)s)",
    )
    g.add_argument(
        "--L0",
        type=float,
        default=d.L0,
        help="horizontal spring free length [m] (default %(default)s)",
    )
    g.add_argument(
        "--slip-force",
        type=float,
        default=d.slip_force,
        help="slip force [N], inf = no friction (default %(default)s)",
    )
    g.add_argument(
        "--zeta", type=float, default=d.zeta, help="viscous damping ratio [-] (default %(default)s)"
    )


def _isolator(ns: argparse.Namespace) -> Isolator:
    return Isolator(
        m=ns.m, kv=ns.kv, kh=ns.kh, a=ns.a, L0=ns.L0, slip_force=ns.slip_force, zeta=ns.zeta
    )


def _cmd_element(ns: argparse.Namespace) -> int:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .plotting import plot_fourier, plot_hysteresis

    iso = _isolator(ns)
    out = Path(ns.out)
    out.mkdir(parents=True, exist_ok=True)
    d = iso.slip_deflection
    base = d if math.isfinite(d) else iso.a / 4
    ratios = [0.8, 1.5, 3.0, 6.0]
    amps = [r * base for r in ratios]

    # Hysteresis loops (paper Fig 3): CSV with one (u, F) column pair per amplitude.
    cols, header = [], []
    for U in amps:
        u, F = hysteresis_loop(iso, U, ns.points)
        cols += [u, F]
        header += [f"u_m@U={U:.6g}", f"F_N@U={U:.6g}"]
    np.savetxt(
        out / "hysteresis_loops.csv",
        np.column_stack(cols),
        delimiter=",",
        header=",".join(header),
        comments="",
    )
    ax = plot_hysteresis(iso, amps, n=ns.points)
    ax.figure.savefig(out / "hysteresis_loops.png", dpi=130)
    plt.close(ax.figure)

    # Fourier coefficients versus U on a log grid from 1e-3 a to 10 a.
    U = np.geomspace(1e-3 * iso.a, 10 * iso.a, ns.grid)
    fs, fc, dfs, dfc = fourier_coefficients(iso, U, derivatives=True)
    psi1 = transition_angle(iso, U)
    w0 = slip_offset(iso, U)
    np.savetxt(
        out / "fourier_coefficients.csv",
        np.column_stack([U, fs, fc, dfs, dfc, w0, psi1, np.pi * U * fc]),
        delimiter=",",
        header="U_m,f_s_N,f_c_N,dfs_dU_N_per_m,dfc_dU_N_per_m,w0_m,psi1_rad,dissipation_per_cycle_J",
        comments="",
    )
    ax = plot_fourier(iso, U)
    ax.figure.savefig(out / "fourier_coefficients.png", dpi=130)
    plt.close(ax.figure)
    (out / "parameters.json").write_text(
        json.dumps(
            {
                **{k: getattr(iso, k) for k in ("m", "kv", "kh", "a", "L0", "slip_force", "zeta")},
                "slip_deflection_m": d,
                "loop_amplitudes_m": amps,
            },
            indent=2,
        )
        + "\n"
    )
    print(
        f"qzsfric element: slip deflection d = {d:.6g} m; wrote hysteresis_loops.{{csv,png}}, "
        f"fourier_coefficients.{{csv,png}}, parameters.json to {out}"
    )
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="qzsfric", description="QZS isolators with dry-friction damping (SI units).")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    e = sub.add_parser(
        "element",
        help="hysteresis loops and Fourier coefficients of the friction element (PNG + CSV)",
    )
    e.add_argument("--out", required=True, help="output directory (created if missing)")
    e.add_argument(
        "--points", type=int, default=721, help="points per hysteresis loop (default %(default)s)"
    )
    e.add_argument(
        "--grid",
        type=int,
        default=400,
        help="amplitudes on the log grid 1e-3 a .. 10 a (default %(default)s)",
    )
    _isolator_options(e)
    e.set_defaults(func=_cmd_element)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    ns = parser.parse_args(argv)
    try:
        return int(ns.func(ns))
    except (ValueError, TypeError) as exc:
        print(f"qzsfric: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
