"""Command line: ``qzsfric reproduce|frf|sweep|random|element``.

Every subcommand takes its options on the command line or from ``--config FILE.toml`` (command
line wins), writes CSV + PNG (+ JSON) into ``--out``, and answers a bad value or an unknown key
with a one-line error naming it, exit code 2, no traceback.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import sys
import tempfile
import threading
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .isolator import Isolator

_ISO_DEFAULTS = Isolator.paper()


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit code 2, no traceback
        self.exit(2, f"qzsfric: error: {message}\n")


class _ConfigError(ValueError):
    pass


# option name (dest) -> TOML section; the TOML key is the option name with '-' or '_'.
_SECTIONS = {
    "isolator": [f.name for f in dataclasses.fields(Isolator)],
    "excitation": [
        "Z",
        "Zhat",
        "omega_min",
        "omega_max",
        "Omega_min",
        "Omega_max",
        "w_min",
        "w_max",
        "step",
        "S0",
        "S0_g2",
        "band",
        "duration",
        "fs",
        "seed",
        "runs",
    ],
    "numerics": [
        "harmonics",
        "settle_cycles",
        "record_cycles",
        "rtol",
        "atol",
        "method",
        "nperseg",
        "threads",
        "transient",
        "max_points",
        "points",
        "grid",
    ],
    "output": ["out", "quick", "no_plot", "quiet"],
}


def _isolator_options(p: argparse.ArgumentParser) -> None:
    d = _ISO_DEFAULTS
    g = p.add_argument_group("isolator (defaults: Table 1 of the paper)")
    g.add_argument("--m", type=float, help=f"mass [kg] (default {d.m})")
    g.add_argument("--kv", type=float, help=f"vertical spring stiffness [N/m] (default {d.kv:g})")
    g.add_argument("--kh", type=float, help=f"horizontal spring stiffness [N/m] (default {d.kh:g})")
    g.add_argument(
        "--a", type=float, help=f"horizontal spring length at equilibrium [m] (default {d.a})"
    )
    g.add_argument("--L0", type=float, help=f"horizontal spring free length [m] (default {d.L0})")
    g.add_argument(
        "--slip-force",
        dest="slip_force",
        type=float,
        help=f"slip force [N], inf = no friction (default {d.slip_force:g})",
    )
    g.add_argument("--zeta", type=float, help=f"viscous damping ratio [-] (default {d.zeta})")
    g.add_argument(
        "--static-load",
        dest="static_load",
        type=float,
        help="static force carried by the friction contact [N], e.g. the payload weight m g "
        f"(default {d.static_load:g}: the paper's model)",
    )
    g.add_argument(
        "--payload-mismatch",
        dest="payload_mismatch",
        type=float,
        help=f"actual payload weight minus the design weight [N] (default {d.payload_mismatch:g})",
    )


def _common(p: argparse.ArgumentParser, out_required: bool = True, quiet: bool = True) -> None:
    p.add_argument(
        "--out",
        help="output directory (created if missing)" + ("; required" if out_required else ""),
    )
    p.add_argument(
        "--config", help="TOML file with [isolator], [excitation], [numerics], [output] tables"
    )
    p.add_argument(
        "--example",
        action="store_true",
        help="print an example --config TOML file of this command and exit",
    )
    if quiet:
        p.add_argument(
            "--quiet", action="store_true", help="no progress bar (it is off when not a terminal)"
        )


def _amplitude_options(g: Any) -> None:
    g.add_argument("--Z", type=float, help="base displacement amplitude [m]")
    g.add_argument("--Zhat", type=float, help="base amplitude over a, Z/a [-] (default 0.055)")


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(
        prog="qzsfric", description="QZS vibration isolators with dry-friction damping (SI units)."
    )
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    r = sub.add_parser(
        "reproduce", help="regenerate the paper's figures (PNG), data (CSV) and a summary table"
    )
    _common(r, quiet=False)
    r.add_argument(
        "--quick",
        action="store_true",
        default=None,
        help="coarser sweeps and fewer, shorter random runs (a first look in about 15 s)",
    )
    r.add_argument("--quiet", action="store_true", help="no progress lines")

    f = sub.add_parser(
        "frf", help="frequency response by harmonic balance with continuation (CSV, PNG, JSON)"
    )
    _common(f)
    _isolator_options(f)
    g = f.add_argument_group("excitation")
    _amplitude_options(g)
    g.add_argument(
        "--Omega-min",
        dest="Omega_min",
        type=float,
        help="window start, omega/omega_n [-] (default 0.02)",
    )
    g.add_argument(
        "--Omega-max",
        dest="Omega_max",
        type=float,
        help="window end, omega/omega_n [-] (default 0.4)",
    )
    g.add_argument(
        "--omega-min",
        dest="omega_min",
        type=float,
        help="window start [rad/s] (overrides --Omega-min)",
    )
    g.add_argument(
        "--omega-max",
        dest="omega_max",
        type=float,
        help="window end [rad/s] (overrides --Omega-max)",
    )
    n = f.add_argument_group("numerics")
    n.add_argument("--harmonics", type=int, help="number of harmonics (default 1)")

    s = sub.add_parser("sweep", help="stepped-sine time integration, up and down (CSV, PNG)")
    _common(s)
    _isolator_options(s)
    g = s.add_argument_group("excitation")
    _amplitude_options(g)
    g.add_argument("--w-min", dest="w_min", type=float, help="lowest frequency [rad/s] (default 3)")
    g.add_argument(
        "--w-max", dest="w_max", type=float, help="highest frequency [rad/s] (default 50)"
    )
    g.add_argument("--step", type=float, help="frequency step [rad/s] (default 0.1)")
    n = s.add_argument_group("numerics")
    n.add_argument(
        "--settle-cycles",
        dest="settle_cycles",
        type=int,
        help="cycles per step before recording (default 10)",
    )
    n.add_argument(
        "--record-cycles",
        dest="record_cycles",
        type=int,
        help="cycles recorded per step (default 5)",
    )
    n.add_argument("--rtol", type=float, help="integrator relative tolerance (default 1e-8)")
    n.add_argument(
        "--atol", type=float, help="integrator absolute tolerance [m, m/s] (default 1e-12)"
    )
    n.add_argument(
        "--method",
        choices=["auto", "dopri5", "dop853"],
        help="Runge-Kutta pair: auto (default) takes DOP853 steps away from the stick/slip "
        "events and Dormand-Prince 5(4) at them; dopri5 throughout",
    )

    m = sub.add_parser("random", help="white-noise Monte Carlo: response PSD and RMS (CSV, PNG)")
    _common(m)
    _isolator_options(m)
    g = m.add_argument_group("excitation")
    g.add_argument(
        "--S0-g2", dest="S0_g2", type=float, help="base-acceleration PSD [g^2/Hz] (default 0.1)"
    )
    g.add_argument(
        "--S0", type=float, help="base-acceleration PSD [(m/s^2)^2/Hz] (overrides --S0-g2)"
    )
    g.add_argument(
        "--band", type=float, nargs=2, metavar=("F_LO", "F_HI"), help="band [Hz] (default 1 500)"
    )
    g.add_argument("--duration", type=float, help="length of each run [s] (default 100)")
    g.add_argument("--fs", type=float, help="sampling rate [Hz] (default 5000)")
    g.add_argument("--seed", type=int, help="campaign seed (default 0)")
    g.add_argument("--runs", type=int, help="number of runs (default 8)")
    n = m.add_argument_group("numerics")
    n.add_argument("--nperseg", type=int, help="Welch segment [samples] (default 4096)")
    n.add_argument(
        "--transient", type=float, help="seconds discarded at the start of each run (default 2)"
    )
    n.add_argument("--threads", type=int, help="threads (default: all cores)")

    d = sub.add_parser(
        "design",
        help="design map of frequency-response metrics over parameters and amplitudes "
        "(NetCDF or CSV, contour PNGs, summary.md)",
    )
    _common(d)

    e = sub.add_parser(
        "element",
        help="hysteresis loops and Fourier coefficients of the friction element (PNG + CSV)",
    )
    _common(e)
    _isolator_options(e)
    n = e.add_argument_group("numerics")
    n.add_argument("--points", type=int, help="points per hysteresis loop (default 721)")
    n.add_argument(
        "--grid", type=int, help="amplitudes on the log grid 1e-3 a .. 10 a (default 400)"
    )
    return p


def _load_config(path: str) -> dict[str, Any]:
    try:
        import tomllib  # type: ignore[import-not-found]
    except ModuleNotFoundError:  # Python 3.10
        import tomli as tomllib  # type: ignore[no-redef]
    try:
        with open(path, "rb") as fh:
            data = tomllib.load(fh)
    except OSError as exc:
        raise _ConfigError(f"--config {path!r}: cannot read it ({exc.strerror})") from exc
    except tomllib.TOMLDecodeError as exc:
        raise _ConfigError(f"--config {path!r}: not valid TOML ({exc})") from exc
    flat: dict[str, Any] = {}
    for section, table in data.items():
        if section not in _SECTIONS:
            raise _ConfigError(
                f"--config {path!r}: unknown table [{section}]; allowed: "
                + ", ".join(f"[{s}]" for s in _SECTIONS)
            )
        if not isinstance(table, dict):
            raise _ConfigError(f"--config {path!r}: {section} must be a table [{section}]")
        for key, value in table.items():
            dest = key.replace("-", "_")
            if dest not in _SECTIONS[section]:
                raise _ConfigError(
                    f"--config {path!r}: unknown key {key!r} in [{section}]; allowed: "
                    + ", ".join(_SECTIONS[section])
                )
            flat[dest] = value
    return flat


def _merge(ns: argparse.Namespace, parser: argparse.ArgumentParser) -> argparse.Namespace:
    """Command line over config file over defaults; config keys must be options of the command."""
    if getattr(ns, "config", None):
        cfg = _load_config(ns.config)
        for k, v in cfg.items():
            if not hasattr(ns, k):
                raise _ConfigError(
                    f"--config {ns.config!r}: key {k!r} does not apply to 'qzsfric {ns.command}'"
                )
            if getattr(ns, k) is None:
                setattr(ns, k, v)
    if not getattr(ns, "out", None):
        raise _ConfigError("--out is required (on the command line or as out in [output])")
    for a, b in _CONFLICTS:
        va, vb = getattr(ns, a, None), getattr(ns, b, None)
        if va is not None and vb is not None:
            raise _ConfigError(
                f"{_flag(a)} = {va!r} and {_flag(b)} = {vb!r} conflict (both given, on the "
                "command line or in --config): give only one of them"
            )
    return ns


#: Options that say the same thing in two ways: giving both is refused, never silently resolved.
_CONFLICTS = [
    ("Z", "Zhat"),
    ("S0", "S0_g2"),
    ("omega_min", "Omega_min"),
    ("omega_max", "Omega_max"),
]


def _flag(dest: str) -> str:
    return "--" + (dest if dest in ("Z", "Zhat", "S0", "L0") else dest.replace("_", "-"))


def _check_out(out: str) -> Path:
    """--out as a writable directory (created if missing), checked BEFORE any computation."""
    p = Path(out)
    if p.exists() and not p.is_dir():
        raise _ConfigError(
            f"--out {out!r} is invalid: it is an existing file; allowed is a directory "
            "(created if missing)"
        )
    try:
        p.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise _ConfigError(
            f"--out {out!r} is invalid: cannot create the directory ({exc.strerror})"
        ) from exc
    try:
        fd, probe = tempfile.mkstemp(dir=p, prefix=".qzsfric-write-test-")
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise _ConfigError(
            f"--out {out!r} is invalid: the directory is not writable ({exc.strerror})"
        ) from exc
    return p


def _progress_on(ns: argparse.Namespace) -> bool:
    """Progress bars go to stderr, only to a terminal, and not with --quiet."""
    return not getattr(ns, "quiet", False) and sys.stderr.isatty()


class _Elapsed:
    """A progress line on stderr for one long call that reports no progress of its own
    (the stepped-sine sweep runs in one call of the core): what runs and the time elapsed,
    refreshed twice a second from a helper thread while the main thread computes (and still
    answers Ctrl-C)."""

    def __init__(self, desc: str, enabled: bool):
        self.bar: Any = None
        self.stop = threading.Event()
        if enabled:
            from tqdm import tqdm

            self.bar = tqdm(
                total=None,
                desc=desc,
                bar_format="{desc}: {elapsed} elapsed",
                file=sys.stderr,
                leave=False,
            )
            self.th = threading.Thread(target=self._tick, daemon=True)

    def _tick(self) -> None:
        while not self.stop.wait(0.5):
            self.bar.refresh()

    def __enter__(self) -> _Elapsed:
        if self.bar is not None:
            self.th.start()
        return self

    def __exit__(self, *exc: Any) -> None:
        if self.bar is not None:
            self.stop.set()
            self.th.join()
            self.bar.close()


def _num(ns: argparse.Namespace, name: str, default: Any) -> Any:
    v = getattr(ns, name, None)
    return default if v is None else v


def _isolator(ns: argparse.Namespace) -> Isolator:
    kw = {k: _num(ns, k, getattr(_ISO_DEFAULTS, k)) for k in _SECTIONS["isolator"]}
    for k, v in kw.items():
        if isinstance(v, str):
            try:
                kw[k] = float(v)
            except ValueError as exc:
                raise ValueError(f"{k} = {v!r} is invalid: must be a number") from exc
    return Isolator(**kw)


def _amplitude(ns: argparse.Namespace, iso: Isolator) -> float:
    if getattr(ns, "Z", None) is not None:
        return float(ns.Z)
    return float(_num(ns, "Zhat", 0.055)) * iso.a


def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _params_json(out: Path, iso: Isolator, **extra: Any) -> None:
    d = {k: getattr(iso, k) for k in _SECTIONS["isolator"]}
    d.update(extra)
    (out / "parameters.json").write_text(json.dumps(d, indent=2, default=str) + "\n")


#: CSV column names with their units ([-] quantities keep their name).
_FRF_UNITS = {
    "omega": "omega_rad_s",
    "Xs": "Xs_m",
    "Xc": "Xc_m",
    "U": "U_m",
    "floquet1": "floquet1_1_per_s",
    "floquet2": "floquet2_1_per_s",
}
_RUN_UNITS = {
    "rms_acc": "rms_acc_m_s2",
    "mean_acc": "mean_acc_m_s2",
    "rms_u": "rms_u_m",
    "max_abs_u": "max_abs_u_m",
    "event_rate": "event_rate_1_per_s",
    "drift": "drift_m",
    "sink_rate": "sink_rate_m_s",
}


def _csv_with_units(df: Any, units: dict[str, str]) -> Any:
    """Columns renamed with their units; a complex column becomes two real ones, NAME_re and
    NAME_im (unit after), so every CSV cell holds one real number or a boolean."""
    import pandas as pd

    cols: dict[str, Any] = {}
    for name in df.columns:
        new = units.get(name, name)
        v = df[name].to_numpy()
        if np.iscomplexobj(v):
            stem, _, unit = new.partition("_")
            head = stem if unit else new
            tail = f"_{unit}" if unit else ""
            cols[f"{head}_re{tail}"] = v.real
            cols[f"{head}_im{tail}"] = v.imag
        else:
            cols[new] = v
    return pd.DataFrame(cols)


def _sweep_table(sw: Any, omega_n: float, n_up: int) -> Any:
    """The sweep as a self-describing table: step number, direction, omega and Omega."""
    import pandas as pd

    n = len(sw.omega)
    return pd.DataFrame(
        {
            "step": np.arange(n),
            "direction": np.where(np.arange(n) < n_up, "up", "down"),
            "omega_rad_s": sw.omega,
            "Omega": sw.omega / omega_n,
            "X_max_m": sw.X_max,
            "T_abs_first_harmonic": sw.T_abs,
            "T_rel_first_harmonic": sw.T_rel,
            "T_abs_half_pp": sw.T_abs_pp,
            "x_mean_m": sw.x_mean,
            "slipped": sw.slipped,
            "cycles": sw.cycles.astype(np.int64),
            "events": sw.events.astype(np.int64),
        }
    )


def _cmd_reproduce(ns: argparse.Namespace) -> int:
    from .reproduce import reproduce

    reproduce(ns.out, quick=bool(ns.quick), progress=not ns.quiet)
    return 0


def _cmd_frf(ns: argparse.Namespace) -> int:
    from ._frf import frf

    iso = _isolator(ns)
    Z = _amplitude(ns, iso)
    wn = iso.omega_n
    w0 = _num(ns, "omega_min", None) or _num(ns, "Omega_min", 0.02) * wn
    w1 = _num(ns, "omega_max", None) or _num(ns, "Omega_max", 0.4) * wn
    H = int(_num(ns, "harmonics", 1))
    # one harmonic takes milliseconds; many take seconds: then show that it runs
    with _Elapsed(f"qzsfric frf: {H} harmonics", _progress_on(ns) and H > 1):
        r = frf(iso, Z, omega=(w0, w1), harmonics=H)
    out = Path(ns.out)
    _csv_with_units(r.to_dataframe(), _FRF_UNITS).to_csv(out / "frf.csv", index=False)
    special = [dict(s._asdict()) for s in r.special]
    (out / "special_points.json").write_text(json.dumps(special, indent=2, default=float) + "\n")
    plt = _plt()
    for kind in ("abs", "rel"):
        ax = r.plot(kind=kind)
        ax.figure.savefig(out / f"frf_{kind}.png", dpi=120)
        plt.close(ax.figure)
    _params_json(out, iso, Z=Z, omega_window=[w0, w1], status=r.status, message=r.message)
    pk = r.peak("abs")
    print(
        f"qzsfric frf: {len(r.omega)} points, status {r.status}; folds at Omega = "
        + (", ".join(f"{w / wn:.4f}" for w in r.folds) or "none")
        + (f"; peak T_abs = {pk.T_abs:.3f} at Omega = {pk.Omega:.4f}" if pk else "")
        + f"; wrote frf.csv, frf_abs.png, frf_rel.png, special_points.json to {out}"
    )
    return 0


def _cmd_sweep(ns: argparse.Namespace) -> int:
    from .timedomain import paper_omegas, stepped_sine

    iso = _isolator(ns)
    Z = _amplitude(ns, iso)
    oms = paper_omegas(
        float(_num(ns, "w_min", 3.0)), float(_num(ns, "w_max", 50.0)), float(_num(ns, "step", 0.1))
    )
    with _Elapsed(f"qzsfric sweep: {len(oms)} frequency steps", _progress_on(ns)):
        sw = stepped_sine(
            iso,
            Z,
            oms,
            settle_cycles=int(_num(ns, "settle_cycles", 10)),
            record_cycles=int(_num(ns, "record_cycles", 5)),
            rtol=float(_num(ns, "rtol", 1e-8)),
            atol=float(_num(ns, "atol", 1e-12)),
            method=str(_num(ns, "method", "auto")),
        )
    out = Path(ns.out)
    n_up = int(np.argmax(oms)) + 1
    wn = iso.omega_n
    _sweep_table(sw, wn, n_up).to_csv(out / "sweep.csv", index=False)
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.4, 4.4), constrained_layout=True)
    ax.plot(sw.omega[:n_up] / wn, sw.T_abs[:n_up], "o", mfc="none", ms=3, label="increasing omega")
    ax.plot(sw.omega[n_up:] / wn, sw.T_abs[n_up:], "x", ms=3, label="decreasing omega")
    ax.set_xlabel(r"$\Omega = \omega/\omega_n$")
    ax.set_ylabel("first-harmonic transmissibility |X1|/Z")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.savefig(out / "sweep.png", dpi=120)
    plt.close(fig)
    _params_json(out, iso, Z=Z, omegas=[float(oms[0]), float(oms.max()), len(oms)])
    print(
        f"qzsfric sweep: {len(oms)} frequency steps, the contact slipped in "
        f"{int(sw.slipped.sum())} of them; wrote sweep.csv, sweep.png to {out}"
    )
    return 0


def _cmd_random(ns: argparse.Namespace) -> int:
    from .montecarlo import monte_carlo
    from .random import g2_per_hz

    iso = _isolator(ns)
    S0 = float(ns.S0) if ns.S0 is not None else g2_per_hz(float(_num(ns, "S0_g2", 0.1)))
    band = tuple(_num(ns, "band", (1.0, 500.0)))
    mc = monte_carlo(
        iso,
        int(_num(ns, "runs", 8)),
        S0,
        band=band,  # type: ignore[arg-type]
        duration=float(_num(ns, "duration", 100.0)),
        fs=float(_num(ns, "fs", 5000.0)),
        seed=int(_num(ns, "seed", 0)),
        nperseg=int(_num(ns, "nperseg", 4096)),
        transient=float(_num(ns, "transient", 2.0)),
        threads=_num(ns, "threads", None),
        progress=_progress_on(ns),
    )
    out = Path(ns.out)
    np.savetxt(
        out / "psd.csv",
        np.column_stack([mc.f, mc.psd_mean, mc.psd_std]),
        delimiter=",",
        header="f_Hz,psd_mean_m2s4_per_Hz,psd_std_m2s4_per_Hz",
        comments="",
    )
    _csv_with_units(mc.to_dataframe(), _RUN_UNITS).to_csv(out / "runs.csv", index=False)
    plt = _plt()
    ax = mc.plot(label=f"RMS {mc.rms_mean:.4g} +- {mc.rms_std:.2g} m/s^2")
    ax.legend(fontsize=8)
    ax.figure.savefig(out / "psd.png", dpi=120)
    plt.close(ax.figure)
    _params_json(out, iso, S0=S0, band=list(band), runs=mc.n_runs, config=mc.config)
    print(
        f"qzsfric random: {len(mc.runs)} runs, RMS acceleration {mc.rms_mean:.4g} "
        f"+- {mc.rms_std:.2g} m/s^2, slip fraction {float(np.mean(mc.slip_fraction)):.3f}; "
        f"wrote psd.csv, runs.csv, psd.png to {out}"
    )
    return 0


def _cmd_element(ns: argparse.Namespace) -> int:
    from .element import fourier_coefficients, hysteresis_loop, slip_offset, transition_angle
    from .plotting import plot_fourier, plot_hysteresis

    plt = _plt()
    iso = _isolator(ns)
    points = int(_num(ns, "points", 721))
    grid = int(_num(ns, "grid", 400))
    if grid < 2 or grid > 10**7:
        raise ValueError(f"grid = {grid} is invalid: allowed range is 2 <= grid <= 1e7")
    out = Path(ns.out)
    d = iso.slip_deflection
    base = d if math.isfinite(d) else iso.a / 4
    amps = [r * base for r in (0.8, 1.5, 3.0, 6.0)]
    cols, header = [], []
    for U in amps:
        u, F = hysteresis_loop(iso, U, points)
        cols += [u, F]
        header += [f"u_m@U={U:.6g}", f"F_N@U={U:.6g}"]
    np.savetxt(
        out / "hysteresis_loops.csv",
        np.column_stack(cols),
        delimiter=",",
        header=",".join(header),
        comments="",
    )
    ax = plot_hysteresis(iso, amps, n=points)
    ax.figure.savefig(out / "hysteresis_loops.png", dpi=130)
    plt.close(ax.figure)
    U = np.geomspace(1e-3 * iso.a, 10 * iso.a, grid)
    fs, fc, dfs, dfc = fourier_coefficients(iso, U, derivatives=True)
    np.savetxt(
        out / "fourier_coefficients.csv",
        np.column_stack(
            [U, fs, fc, dfs, dfc, slip_offset(iso, U), transition_angle(iso, U), np.pi * U * fc]
        ),
        delimiter=",",
        header="U_m,f_s_N,f_c_N,dfs_dU_N_per_m,dfc_dU_N_per_m,w0_m,psi1_rad,dissipation_per_cycle_J",
        comments="",
    )
    ax = plot_fourier(iso, U)
    ax.figure.savefig(out / "fourier_coefficients.png", dpi=130)
    plt.close(ax.figure)
    _params_json(out, iso, slip_deflection_m=d, loop_amplitudes_m=amps)
    print(
        f"qzsfric element: slip deflection d = {d:.6g} m; wrote hysteresis_loops.{{csv,png}}, "
        f"fourier_coefficients.{{csv,png}}, parameters.json to {out}"
    )
    return 0


_COMMANDS = {
    "reproduce": _cmd_reproduce,
    "frf": _cmd_frf,
    "sweep": _cmd_sweep,
    "random": _cmd_random,
    "element": _cmd_element,
}


def _example(command: str) -> str:
    """The example --config file of a command (shipped in the package)."""
    from importlib import resources

    return (resources.files("qzsfric") / "_examples" / f"{command}.toml").read_text()


def _one_line_warning(
    message: Warning | str,
    category: type[Warning],
    filename: str,
    lineno: int,
    file: Any = None,
    line: str | None = None,
) -> None:
    """Warnings in the CLI: one line on stderr, no file name or source line."""
    text = str(message).splitlines()[0] if str(message) else category.__name__
    print(f"qzsfric: warning: {text}", file=sys.stderr if file is None else file)


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    ns = parser.parse_args(argv)
    if getattr(ns, "example", False):
        sys.stdout.write(_example(ns.command))
        return 0
    shown = warnings.showwarning
    warnings.showwarning = _one_line_warning
    try:
        if ns.command == "design":  # its config has tables of its own (_design_cli)
            if not ns.out or not ns.config:
                raise _ConfigError("qzsfric design needs --config FILE.toml and --out DIR")
            from . import _design_cli

            return _design_cli.run(ns.config, _check_out(ns.out), _progress_on(ns))
        ns = _merge(ns, parser)
        _check_out(ns.out)  # before any computation: a bad --out never loses a campaign
        return int(_COMMANDS[ns.command](ns))
    except (ValueError, TypeError, NotImplementedError) as exc:
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        print(f"qzsfric: error: {msg}", file=sys.stderr)
        return 2
    except RuntimeError as exc:  # qzsfric.SolverError and other numerical failures
        print(f"qzsfric: {type(exc).__name__}: {str(exc).splitlines()[0]}", file=sys.stderr)
        return 1
    except OSError as exc:  # e.g. the disk filled up while writing the results
        where = f" ({exc.filename})" if exc.filename else ""
        print(f"qzsfric: error: cannot write the results{where}: {exc.strerror}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("qzsfric: interrupted", file=sys.stderr)
        return 130
    finally:
        warnings.showwarning = shown


if __name__ == "__main__":
    raise SystemExit(main())
