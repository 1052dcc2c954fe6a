"""``qzsfric design --config study.toml --out DIR``: a design map, its contour plots and a
summary (the command line's design study; the example config is ``_examples/design.toml``)."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np

from .isolator import Isolator

G = 9.80665  # standard gravity [m/s^2]

_TABLES = {
    "isolator": [f.name for f in dataclasses.fields(Isolator)],
    "vary": None,  # any isolator field (checked by design_map)
    "excitation": [
        "Zhat",
        "Z",
        "Omega_min",
        "Omega_max",
        "omega_min",
        "omega_max",
        "harmonics",
    ],
    "constraints": [
        "isolation_onset_max",
        "stroke_max",
        "slip_force_over_deadweight",
        "ratchet_free",
    ],
    # the white-noise RMS objective (optimize_design's): Monte Carlo per design of the grid
    "white_noise": ["S0", "band", "duration", "fs", "n_runs", "seed"],
    "plot": ["metrics", "x", "y", "objective", "objectives"],
    "output": ["out", "quiet"],
}


def _fail(msg: str) -> None:
    raise ValueError(msg)


def load(path: str) -> dict[str, Any]:
    """The study config as nested dicts, every table and key checked."""
    try:
        import tomllib  # type: ignore[import-not-found]
    except ModuleNotFoundError:  # Python 3.10
        import tomli as tomllib  # type: ignore[no-redef]

    try:
        with open(path, "rb") as fh:
            cfg = tomllib.load(fh)
    except OSError as exc:
        _fail(f"--config {path!r}: cannot read it ({exc.strerror})")
    except tomllib.TOMLDecodeError as exc:
        _fail(f"--config {path!r}: not valid TOML ({exc})")
    for t, v in cfg.items():
        if t not in _TABLES:
            _fail(f"--config {path!r}: unknown table [{t}]; allowed: " + ", ".join(_TABLES))
        if not isinstance(v, dict):
            _fail(f"--config {path!r}: {t} must be a table [{t}]")
        keys = _TABLES[t]
        for k in v:
            if keys is not None and k not in keys:
                _fail(f"--config {path!r}: unknown key {k!r} in [{t}]; allowed: " + ", ".join(keys))
    if not cfg.get("vary"):
        _fail(f"--config {path!r}: [vary] must name at least one parameter")
    return cfg


def _values(name: str, spec: Any) -> list[float]:
    if isinstance(spec, dict):
        if set(spec) != {"min", "max", "num"}:
            _fail(f"{name} = {spec!r} is invalid: allowed are a list or {{min, max, num}}")
        lo, hi, num = spec["min"], spec["max"], spec["num"]
        if not (isinstance(num, int) and num >= 1):
            _fail(f"{name}.num = {num!r} is invalid: allowed range is integers >= 1")
        if not (hi > lo or (num == 1 and hi == lo)):
            _fail(f"{name} = {spec!r} is invalid: the range is empty or reversed (need min < max)")
        return list(np.linspace(float(lo), float(hi), num))
    if isinstance(spec, (int, float)):
        return [float(spec)]
    return list(spec)


def admissible(ds: Any, cons: dict[str, float], over: list[str]) -> Any:
    """Boolean DataArray: the entries meeting every constraint, worst case over ``over``."""
    import xarray as xr

    ok = ds["peak_T_abs"].notnull()
    if "isolation_onset_max" in cons:
        ok = ok & (ds["isolation_onset"] <= float(cons["isolation_onset_max"]))
    if "stroke_max" in cons:
        ok = ok & (ds["stroke"] <= float(cons["stroke_max"]))
    if "ratchet_free" in cons:  # the smallest ratchet-free amplitude against the largest
        ok = ok & (ds["ratchet_free_Z"] >= _ratchet_factor(cons) * ds["Z_max"])
    if "slip_force_over_deadweight" in cons:
        sf = ds["slip_force"] if "slip_force" in ds.coords else ds.attrs["iso_slip_force"]
        m = ds["m"] if "m" in ds.coords else ds.attrs["iso_m"]
        sl = ds["static_load"] if "static_load" in ds.coords else ds.attrs["iso_static_load"]
        w = xr.where(sl > 0, sl, m * G)  # the deadweight: the static load, or m g without one
        ok = ok & (sf >= float(cons["slip_force_over_deadweight"]) * w)
    dims = [d for d in over if d in ok.dims]
    return ok.all(dim=dims) if dims else ok


def _ratchet_factor(cons: dict[str, Any]) -> float:
    v = cons["ratchet_free"]
    return 1.0 if v is True else float(v)


def _check_constraints(cons: dict[str, Any], iso: Isolator, vary: dict[str, Any]) -> None:
    """One-line errors for constraint values (the keys are checked by ``load``)."""
    for k, v in cons.items():
        if k == "ratchet_free":
            if v is False:
                continue
            if not (v is True or (isinstance(v, (int, float)) and np.isfinite(v) and v >= 1)):
                _fail(
                    f"[constraints] ratchet_free = {v!r} is invalid: allowed are true, false or "
                    "a factor >= 1 on the largest amplitude"
                )
            if iso.static_load == 0 and "static_load" not in vary:
                _fail(
                    "[constraints] ratchet_free needs a static load: static_load = 0.0 is "
                    "invalid, allowed range is 0 < static_load < slip_force [N] ([isolator] or "
                    "[vary])"
                )
            if iso.payload_mismatch != 0 or "payload_mismatch" in vary:
                _fail(
                    f"[constraints] ratchet_free needs the design payload: payload_mismatch = "
                    f"{iso.payload_mismatch!r} (or varied) is invalid, allowed value is 0 [N]"
                )
        elif isinstance(v, bool) or not (isinstance(v, (int, float)) and np.isfinite(v) and v > 0):
            _fail(f"[constraints] {k} = {v!r} is invalid: allowed range is 0 < value < inf")


def _white_noise(spec: dict[str, Any]) -> dict[str, Any]:
    """The [white_noise] table as ``monte_carlo`` keywords (n_runs apart), checked."""
    if "S0" not in spec:
        _fail(
            "[white_noise] needs S0 [(m/s^2)^2/Hz]; allowed keys: "
            + ", ".join(_TABLES["white_noise"])
        )
    wn = dict(spec)
    n_runs = wn.pop("n_runs", 16)
    if isinstance(n_runs, bool) or not isinstance(n_runs, int) or n_runs < 2:
        _fail(f"[white_noise] n_runs = {n_runs!r} is invalid: allowed are integers >= 2")
    if "band" in wn:
        b = wn["band"]
        if not (isinstance(b, list) and len(b) == 2):
            _fail(f"[white_noise] band = {b!r} is invalid: allowed is [f_lo, f_hi] [Hz]")
        wn["band"] = (float(b[0]), float(b[1]))
    wn["n_runs"] = n_runs
    return wn


def _rms_map(iso: Isolator, ds: Any, zname: str, wn: dict[str, Any], progress: bool) -> Any:
    """Mean RMS absolute acceleration [m/s^2] and its standard error per design of the map
    (the amplitude dimension apart), by Monte Carlo with the same seed for every design
    (common random numbers), as ``optimize_design``'s white-noise objective."""
    import xarray as xr

    from .montecarlo import monte_carlo

    kw = dict(wn)
    n_runs = kw.pop("n_runs")
    dims = [d for d in ds["peak_T_abs"].dims if d != zname]
    shape = tuple(ds.sizes[d] for d in dims)
    mean = np.full(shape, np.nan)
    err = np.full(shape, np.nan)
    for idx in np.ndindex(*shape):
        d = iso.replace(**{k: float(ds[k].values[i]) for k, i in zip(dims, idx, strict=True)})
        rms = np.asarray(monte_carlo(d, int(n_runs), progress=False, **kw).rms, dtype=float)
        mean[idx] = float(rms.mean())
        err[idx] = float(rms.std(ddof=1) / np.sqrt(rms.size))
    unit = {"units": "m/s^2"}
    return xr.Dataset(
        {
            "rms_acc": (
                dims,
                mean,
                {**unit, "long_name": f"mean RMS absolute acceleration over {n_runs} runs"},
            ),
            "rms_acc_error": (
                dims,
                err,
                {**unit, "long_name": "standard error of rms_acc (runs' std / sqrt(runs))"},
            ),
        },
        coords={d: ds[d] for d in dims},
    )


def _ratchet_vars(iso: Isolator, ds: Any, zname: str, window: tuple[float, float]) -> Any:
    """Per design: the smallest ratchet-free base amplitude over the window [m]
    (``ratchet_free_over_window``) and the largest amplitude of the map [m]."""
    import xarray as xr

    from ._ratchet import ratchet_free_over_window

    dims = [d for d in ds["peak_T_abs"].dims if d != zname]
    shape = tuple(ds.sizes[d] for d in dims)
    zfree = np.full(shape, np.nan)
    zmax = np.full(shape, np.nan)
    top = float(np.max(ds[zname].values))
    for idx in np.ndindex(*shape):
        d = iso.replace(**{k: float(ds[k].values[i]) for k, i in zip(dims, idx, strict=True)})
        zmax[idx] = top * (d.a if zname == "Zhat" else 1.0)
        # -inf: the contact cannot hold the static load at rest (never ratchet-free)
        zfree[idx] = (
            ratchet_free_over_window(d, window)[0] if d.static_load < d.slip_force else -np.inf
        )
    return xr.Dataset(
        {
            "ratchet_free_Z": (
                dims,
                zfree,
                {"units": "m", "long_name": "smallest ratchet-free base amplitude over the window"},
            ),
            "Z_max": (dims, zmax, {"units": "m", "long_name": "largest base amplitude of the map"}),
        },
        coords={d: ds[d] for d in dims},
    )


def run(config: str, out: Path, progress: bool) -> int:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ._design import METRICS, design_map

    cfg = load(config)
    iso = Isolator(**{k: float(v) for k, v in cfg.get("isolator", {}).items()})
    vary = {k: _values(k, v) for k, v in cfg["vary"].items()}
    ex = cfg.get("excitation", {})
    if ("Zhat" in ex) == ("Z" in ex):
        _fail("[excitation] needs exactly one of Zhat = [...] or Z = [...]")
    zname = "Zhat" if "Zhat" in ex else "Z"
    zs = _values(zname, ex[zname])
    wn = iso.omega_n

    def w(name: str, default: float) -> float:
        if name.lower() in ex and name.replace("o", "O", 1) in ex:
            _fail(f"[excitation]: give {name} or {name.replace('o', 'O', 1)}, not both")
        if name in ex:
            return float(ex[name])
        big = name.replace("o", "O", 1)
        return float(ex.get(big, default)) * wn

    window = (w("omega_min", 0.02), w("omega_max", 0.4))
    harmonics = ex.get("harmonics", 1)
    cons = dict(cfg.get("constraints", {}))
    _check_constraints(cons, iso, vary)
    if cons.get("ratchet_free") is False:
        del cons["ratchet_free"]
    wn_spec = _white_noise(cfg["white_noise"]) if "white_noise" in cfg else None
    plot = cfg.get("plot", {})
    objective = plot.get("objective", "rms_acc" if wn_spec is not None else "peak_T_abs")
    if objective not in list(METRICS) + (["rms_acc"] if wn_spec is not None else []):
        allowed = "the map's metrics" + (", rms_acc" if wn_spec is not None else "")
        _fail(
            f"[plot] objective = {objective!r} is invalid: allowed are {allowed} "
            "(rms_acc needs a [white_noise] table)"
        )
    ds = design_map(
        iso, vary=vary, omega=window, harmonics=harmonics, progress=progress, **{zname: zs}
    )
    if "ratchet_free" in cons:
        ds = ds.merge(_ratchet_vars(iso, ds, zname, window))
    if wn_spec is not None:
        ds = ds.merge(_rms_map(iso, ds, zname, wn_spec, progress))
    dims = list(ds["peak_T_abs"].dims)
    # the grid optimum: least worst case over the amplitudes among admissible designs
    adm_design = admissible(ds, cons, [zname])
    worst = ds[objective].max(dim=zname) if zname in ds[objective].dims else ds[objective]
    cand = worst.where(adm_design)
    best = None
    if bool(cand.notnull().any()):
        idx = cand.argmin(dim=[d for d in cand.dims]) if cand.dims else {}
        best = {d: float(ds[d][int(i)]) for d, i in idx.items()}
        best_val = float(cand.isel(**{d: int(i) for d, i in idx.items()}))

    # data: NetCDF (scipy's netCDF3 writer) or CSV
    written = []
    try:
        ds.to_netcdf(out / "design_map.nc", engine="scipy")
        written.append("design_map.nc (NetCDF 3, written with scipy)")
    except (ImportError, ValueError):
        ds.to_dataframe().to_csv(out / "design_map.csv")
        written.append("design_map.csv")

    # contour plots over (x, y), worst case over the other dimensions
    x = plot.get("x", dims[0])
    y = plot.get("y", dims[1] if len(dims) > 1 else dims[0])
    for d in (x, y):
        if d not in dims:
            _fail(f"[plot] {d!r} is invalid: allowed are the map's dimensions {', '.join(dims)}")
    figs = []
    skipped = None
    if x != y and min(ds.sizes[x], ds.sizes[y]) < 2:  # a contour needs two values per axis
        skipped = f"no contour plots: {x} or {y} has a single value"
    elif x != y:
        others = [d for d in dims if d not in (x, y)]
        adm = admissible(ds, cons, others)
        for metric in plot.get("metrics", [objective]):
            if metric not in ds:
                _fail(f"[plot] metric {metric!r} is invalid: allowed are the map's metrics")
            if any(d not in ds[metric].dims for d in (x, y)):
                _fail(
                    f"[plot] metric {metric!r} is invalid over ({x}, {y}): it has the "
                    f"dimensions {', '.join(ds[metric].dims)} only"
                )
            red = [d for d in others if d in ds[metric].dims]
            da = ds[metric].max(dim=red) if red else ds[metric]
            da = da.transpose(y, x)
            fig, ax = plt.subplots(figsize=(6.4, 4.8), constrained_layout=True)
            vals = np.where(np.isfinite(da.values), da.values, np.nan)
            cs = ax.contourf(ds[x].values, ds[y].values, vals, levels=14, cmap="viridis")
            fig.colorbar(cs, ax=ax, label=f"{metric} [{ds[metric].attrs.get('units', '')}]")
            a = adm.transpose(y, x).values if adm.dims else np.full(vals.shape, bool(adm))
            ax.contourf(
                ds[x].values,
                ds[y].values,
                a.astype(float),
                levels=[0.5, 1.5],
                colors="none",
                hatches=["//"],
            )
            if best is not None and x in best:
                yb = best.get(y)
                if yb is None:
                    ax.axvline(best[x], color="r", lw=1.2, label="grid optimum")
                else:
                    ax.plot(best[x], yb, "r*", ms=14, label="grid optimum")
                ax.legend(fontsize=8, loc="upper left")
            ax.set_xlabel(x)
            ax.set_ylabel(y)
            ax.set_title(f"{metric} (hatched: admissible)", fontsize=10)
            name = f"contour_{metric}.png"
            fig.savefig(out / name, dpi=110)
            plt.close(fig)
            figs.append(name)

    # the Pareto front of two competing objectives among the admissible designs
    front = None
    if "objectives" in plot:
        from ._optimize import front_of_map, plot_pareto

        objs = plot["objectives"]
        if not (isinstance(objs, list) and len(objs) == 2 and all(o in ds for o in objs)):
            _fail(f"[plot] objectives = {objs!r} is invalid: allowed are two of the map's metrics")
        front, every = front_of_map(ds.where(adm_design), (objs[0], objs[1]), zname)
        front.to_csv(out / "pareto_front.csv", index=False)
        written.append("pareto_front.csv")
        fig, ax = plt.subplots(figsize=(6.4, 4.8), constrained_layout=True)
        plot_pareto(front, ax=ax, designs=every)
        ax.set_title(
            f"worst case over {zname}; admissible designs ({len(every)}), front ({len(front)})",
            fontsize=10,
        )
        fig.savefig(out / "pareto_front.png", dpi=110)
        plt.close(fig)
        figs.append("pareto_front.png")

    lines = [
        "# Design study",
        "",
        f"Base design: {iso!r}.",
        "Varied: "
        + ", ".join(f"{k} ({len(v)} values, {v[0]:g} .. {v[-1]:g})" for k, v in vary.items())
        + f"; {zname}: {len(zs)} values, {zs[0]:g} .. {zs[-1]:g}.",
        f"Window: omega = {window[0]:.4g} .. {window[1]:.4g} rad/s; {int(ds['status'].size)} "
        f"frequency responses (harmonics = {harmonics}), "
        f"{int((ds['status'] != 0).sum())} not complete.",
        "",
        "Constraints (worst case over the amplitudes): "
        + (", ".join(f"{k} = {v}" for k, v in cons.items()) or "none"),
        "",
    ]
    if wn_spec is not None:
        kw = ", ".join(f"{k} = {v}" for k, v in wn_spec.items())
        lines += [
            f"White noise ({kw}): rms_acc is the mean RMS absolute acceleration [m/s^2] of "
            f"{wn_spec['n_runs']} Monte Carlo runs per design, the same seed for every design "
            "(common random numbers, as in optimize_design: the objective is smooth across "
            "designs); rms_acc_error is its sampling error (standard error of the mean), "
            f"largest {float(ds['rms_acc_error'].max()):.3g} m/s^2 over the grid.",
            "",
        ]
    if best is None:
        lines.append("No design of the grid meets every constraint.")
        for k, v in cons.items():
            one = admissible(ds, {k: v}, [zname])
            lines.append(f"- {k} = {v}: met by {int(one.sum())} of {int(one.size)} designs")
    else:
        per_z = zname in ds[objective].dims
        what = f"worst-case {objective}" if per_z else objective
        lines.append(
            f"Grid optimum (least {what}{' over the amplitudes' if per_z else ''} among "
            f"admissible designs): {', '.join(f'{k} = {v:g}' for k, v in best.items())}, "
            f"{what} = {best_val:.4g}."
        )
        sel = ds.sel(**best)
        for k, limit, metric in (
            ("isolation_onset_max", cons.get("isolation_onset_max"), "isolation_onset"),
            ("stroke_max", cons.get("stroke_max"), "stroke"),
        ):
            if limit is not None:
                worst_c = float(sel[metric].max())
                lines.append(f"- {k}: worst case {worst_c:.4g} against the limit {limit}")
        if "ratchet_free" in cons:
            zf, zm = float(sel["ratchet_free_Z"]), float(sel["Z_max"])
            lines.append(
                f"- ratchet_free (factor {_ratchet_factor(cons):g}): ratchet-free up to "
                f"Z = {zf:.4g} m over the window against the largest amplitude {zm:.4g} m"
            )
        if wn_spec is not None:
            lines.append(
                f"- rms_acc = {float(sel['rms_acc']):.5g} +- {float(sel['rms_acc_error']):.2g} "
                "m/s^2 (standard error of the mean over the runs)"
            )
    if front is not None:
        o1, o2 = front.attrs["objectives"]
        lines += [
            "",
            f"Pareto front of worst-case {o1} against worst-case {o2} (admissible designs, "
            f"both minimised): {len(front)} designs, {o1} {front[o1].min():.4g} .. "
            f"{front[o1].max():.4g}, {o2} {front[o2].min():.4g} .. {front[o2].max():.4g}.",
        ]
    lines += ["", "Files: " + ", ".join(written + figs) + (f" ({skipped})" if skipped else ""), ""]
    (out / "summary.md").write_text("\n".join(lines))
    return 0
