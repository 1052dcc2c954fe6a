"""Design studies: maps of frequency-response metrics over parameters and base amplitudes.

``qf.design_map`` evaluates every combination of the varied isolator parameters and base
amplitudes in the Rust core (all cores, GIL released, Ctrl-C honoured, a progress bar), each
entry computed exactly as ``qf.frf(...).metrics()`` computes it for that design alone (the same
continuation, the same metric code), and returns an ``xarray.Dataset``.
"""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import math
import os
import warnings
from types import SimpleNamespace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _core
from ._errors import check_omega_window
from ._runner import cancelling, run_polled
from .continuation import ContinuationOptions, core_options_for
from .isolator import Isolator
from .mhb import _check_harmonics

__all__ = ["METRICS", "DesignWarning", "design_map"]

#: Metric name -> (unit, definition). The definitions are those of ``design_map``'s docstring.
METRICS: dict[str, tuple[str, str]] = {
    "peak_T_abs": ("-", "largest T_abs = |X1|/Z on stable points of the branch in the window"),
    "omega_peak_T_abs": ("rad/s", "omega where peak_T_abs occurs"),
    "peak_T_rel": ("-", "largest T_rel = U/Z on stable points of the branch in the window"),
    "omega_peak_T_rel": ("rad/s", "omega where peak_T_rel occurs"),
    "jump_down": ("rad/s", "first fold in branch order where an upward sweep jumps (NaN: none)"),
    "jump_up": ("rad/s", "last fold in branch order where a downward sweep jumps (NaN: none)"),
    "slip_onset": ("rad/s", "lowest omega of the stick-slip stretches of the branch (NaN: none)"),
    "slip_end": ("rad/s", "highest omega of the stick-slip stretches of the branch (NaN: none)"),
    "isolation_onset": (
        "rad/s",
        "lowest omega above which T_abs < 1 on every stable point in the window "
        "(w_min: isolates everywhere; inf: not within the window)",
    ),
    "stroke": ("m", "largest relative amplitude U on stable points in the window"),
    "energy_at_peak": (
        "J",
        "energy dissipated per cycle at the peak_T_abs point: pi c omega U^2 + 4 F (U - d)+ "
        "(NaN at harmonics > 1)",
    ),
    "slips": ("-", "1 if the contact slips at some stable point in the window, else 0"),
}
_CORE_METRICS = list(_core.DESIGN_METRICS)
_CORE_PARAMS = list(_core.DESIGN_PARAMS)  # m, kv, kh, a, L0, slip_force, zeta, Z
assert _CORE_METRICS == list(METRICS)
#: Isolator fields of a design row (in the core's order; Z follows them).
_ISO_FIELDS = _CORE_PARAMS[:7] + ["static_load", "payload_mismatch"]
#: Status codes of an entry.
STATUS = {
    -1: "failed",
    0: "complete",
    1: "point_cap",
    2: "omega_cap",
    3: "step_underflow",
    4: "amplitude_cap",
}
#: Refuse maps whose result arrays would need more than this [bytes].
MAX_BYTES = 2 * 1024**3


class DesignWarning(UserWarning):
    """Some entries of a design map failed or stopped early (see the ``status`` variable)."""


def _allowed_names() -> list[str]:
    return [f.name for f in dataclasses.fields(Isolator) if f.name in _ISO_FIELDS]


def _axis(name: str, values: Any) -> NDArray[np.float64]:
    try:
        v = np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(
            f"{name} = {values!r} is invalid: allowed are 1-D sequences of finite numbers"
        ) from None
    v = np.atleast_1d(v)
    if v.ndim != 1 or v.size == 0:
        raise ValueError(
            f"{name} = {values!r} is invalid: allowed are non-empty 1-D sequences of numbers"
        )
    if not np.all(np.isfinite(v)):
        raise ValueError(f"{name} = {values!r} is invalid: every value must be finite")
    if v.size > 1 and not np.all(np.diff(v) > 0):
        raise ValueError(
            f"{name} = {values!r} is invalid: values must be strictly increasing "
            "(reversed or repeated values are refused)"
        )
    return v


def _core_options(options: ContinuationOptions | None, w_max: float) -> SimpleNamespace:
    return core_options_for(options, w_max)


def _map_chunk(
    rows: NDArray[np.float64],
    window: tuple[float, float],
    options: dict[str, Any],
    gradients: bool,
    threads: int = 1,
) -> tuple[Any, Any, Any, list[tuple[int, str]]]:
    """Metrics of the rows (module level, so that executors can pickle it)."""
    return _core.design_map(
        np.ascontiguousarray(rows), window, SimpleNamespace(**options), gradients, threads
    )


def _progress(total: int, enabled: bool) -> Any:
    if not enabled:
        return None
    from tqdm.auto import tqdm

    return tqdm(total=total, unit="design", desc="design_map", leave=False)


def design_map(
    iso: Isolator,
    vary: dict[str, ArrayLike],
    Zhat: ArrayLike | None = None,
    Z: ArrayLike | None = None,
    omega: tuple[float, float] | None = None,
    harmonics: int = 1,
    metrics: list[str] | None = None,
    gradients: bool = False,
    executor: cf.Executor | None = None,
    progress: bool = True,
    *,
    options: ContinuationOptions | None = None,
    chunk_size: int | None = None,
    threads: int | None = None,
    store: str | os.PathLike[str] | None = None,
) -> Any:
    """Frequency-response metrics over every combination of parameters and base amplitudes.

    Each entry is the branch of ``qf.frf(design, Z, omega, harmonics=harmonics,
    options=options)`` (the same continuation and far end) and its metrics, computed by the
    same core code as ``FRF.metrics()``: the entries are bit for bit those of the single calls.

    Parameters
    ----------
    iso : Isolator
        The base design; the varied fields replace its values.
    vary : dict
        ``{name: values}``, ``name`` an Isolator field (m, kv, kh, a, L0, slip_force, zeta,
        static_load, payload_mismatch), the values strictly increasing, finite, in SI units.
        Dimensions follow the dict's order. The single-harmonic balance (like ``qf.frf``) does
        not read static_load and payload_mismatch: the metrics are constant along them (their
        sensitivities are 0); they matter for the ``slip_force_over_deadweight`` constraint of
        :func:`optimize_design`.
    Zhat, Z : sequence of float
        Base amplitudes, exactly one of them: ``Zhat`` = Z / a [-] (with ``a`` of each design)
        or ``Z`` [m]; strictly increasing, > 0. The last dimension ("Zhat" or "Z").
    omega : (float, float)
        Frequency window (w_min, w_max) [rad/s], 0 < w_min < w_max < inf.
    harmonics : int
        Highest harmonic order H, 1 <= H <= 200. 1: the closed-form single-harmonic balance;
        H > 1: the multi-harmonic (AFT) balance on the odd orders 1, 3, ..., H with the default
        samples per period and Hill stability, as ``qf.frf(..., harmonics=H)``. At H > 1 the
        metrics read the first harmonic, as the multi-harmonic FRF's ``T_abs``, ``T_rel`` and
        ``U`` do: ``peak_T_abs`` is the largest |X1|/Z, ``peak_T_rel`` and ``stroke`` the
        largest first-harmonic amplitude U1 of u (over Z, and in m); the half peak-to-peak
        values of the time signals (``FRF.T_abs_pp``, ``T_rel_pp``) are not metrics. The fold,
        slip and isolation-onset frequencies are those of the multi-harmonic branch (slip: the
        element slips somewhere in the period; isolation onset: |X1|/Z = 1 located by Newton
        on the multi-harmonic residual). ``energy_at_peak`` is NaN (its formula is the
        single-harmonic one) and ``gradients=True`` is refused.
    metrics : list of str, optional
        The metric variables to keep (default all, see below).
    gradients : bool
        Add ``d_<metric>_d_<name>`` for each varied name: the derivative of the metric with
        respect to that parameter at fixed others (with ``Zhat`` given and ``a`` varied, at
        fixed Zhat), by the implicit-function theorem on the harmonic-balance residual at the
        metric's defining point (fold, smooth peak, slip kink U = d, T_abs = 1 crossing, window
        edge). NaN where the metric is not pinned by such a condition (a maximum on an unrefined
        branch point, at a stability change, at a branch end) and for ``slips``.
    executor : concurrent.futures.Executor, optional
        None: in this process on all cores (Rust threads). Otherwise chunks of entries are
        submitted to it (a ``ProcessPoolExecutor``, ``dask.distributed.Client.get_executor()``),
        each run single-threaded on its worker; the results are identical.
    progress : bool
        Show a tqdm progress bar (fed by finished entries, or by chunks with an executor).
    options : ContinuationOptions, optional
        As for ``qf.frf``.
    chunk_size : int, optional
        Entries per chunk with an executor (default: about 4 chunks per worker).
    threads : int, optional
        Threads for the in-process run (default all cores).
    store : path, optional
        A directory for atomic per-chunk checkpoints (``manifest.json`` and one ``.npz`` per
        finished chunk of ``chunk_size`` entries, default about 20 chunks): rerunning the same
        call after a crash or Ctrl-C computes only the missing chunks. A store made by a map
        with other settings is refused; a damaged chunk is recomputed. The result is identical.

    Returns
    -------
    xarray.Dataset
        One dimension per varied name (in the order given) then "Zhat" (or "Z"), coordinates in
        SI (with "Z" [m] as a 2-D coordinate when Zhat is given and ``a`` varies). Variables:

        * ``peak_T_abs`` [-], ``omega_peak_T_abs`` [rad/s]: the worst steady absolute
          transmissibility |X1|/Z over the stable branch points and the refined special points
          (folds, peaks, slip kinks) at the edge of or on stable stretches, in the window;
          where it occurs.
        * ``peak_T_rel`` [-], ``omega_peak_T_rel`` [rad/s]: the same for U/Z.
        * ``jump_down`` [rad/s]: the first fold in branch order where an upward sweep loses the
          branch (the branch starts at w_min where an upward sweep starts); ``jump_up``
          [rad/s]: the last fold in branch order where a downward sweep loses it. NaN where
          there is none in the window.
        * ``slip_onset``, ``slip_end`` [rad/s]: the lowest and highest omega of the stick-slip
          stretches of the branch (``FRF.slip_extents``), NaN where the contact never slips.
        * ``isolation_onset`` [rad/s]: the lowest omega above which T_abs < 1 at every stable
          point in the window (crossings T_abs = 1 located by Newton on the residual); w_min
          when it isolates over the whole window, inf when not within the window.
        * ``stroke`` [m]: the largest relative amplitude U on stable points in the window.
        * ``energy_at_peak`` [J]: energy dissipated per cycle at the ``peak_T_abs`` point,
          pi c omega U^2 (viscous) + 4 F (U - d) (friction, F the slip force, d the slip
          deflection, when U > d); NaN at harmonics > 1.
        * ``slips`` [-]: 1 where the contact slips at some stable point in the window, else 0.
        * ``status`` [-]: 0 complete, 1 point_cap, 2 omega_cap, 3 step_underflow,
          4 amplitude_cap, -1 failed (no solution at w_min; metrics NaN, with a warning).

        ``attrs`` hold the base isolator, the window, harmonics and the qzsfric version.
    """
    import xarray as xr

    if not isinstance(iso, Isolator):
        raise TypeError(f"iso must be a qzsfric.Isolator, got {type(iso).__name__}")
    if not isinstance(vary, dict):
        raise TypeError(f"vary must be a dict of name -> values, got {type(vary).__name__}")
    allowed = _allowed_names()
    for name in vary:
        if name not in allowed:
            raise ValueError(
                f"vary name {name!r} is invalid: allowed names are {', '.join(allowed)}"
            )
    axes = {name: _axis(name, vals) for name, vals in vary.items()}
    if (Zhat is None) == (Z is None):
        raise ValueError("give exactly one of Zhat = [...] (Z / a) or Z = [...] [m]")
    zname = "Zhat" if Z is None else "Z"
    zs = _axis(zname, Zhat if Z is None else Z)
    if np.any(zs <= 0):
        raise ValueError(f"{zname} = {zs.tolist()!r} is invalid: allowed range is 0 < {zname}")
    if omega is None:
        raise ValueError("omega = None is invalid: give the window (w_min, w_max) [rad/s]")
    window = check_omega_window(omega)
    harmonics = _check_harmonics(harmonics)
    if gradients and harmonics != 1:
        raise ValueError(
            f"gradients = True is invalid with harmonics = {harmonics}: sensitivities exist for "
            "harmonics = 1 only (allowed: gradients = False)"
        )
    names = list(METRICS) if metrics is None else list(metrics)
    for m in names:
        if m not in METRICS:
            raise ValueError(f"metric {m!r} is invalid: allowed metrics are {', '.join(METRICS)}")
    if chunk_size is not None and (
        isinstance(chunk_size, bool)
        or not isinstance(chunk_size, (int, np.integer))
        or chunk_size < 1
    ):
        raise ValueError(f"chunk_size = {chunk_size!r} is invalid: allowed range is integers >= 1")
    threads = 0 if threads is None else threads
    if isinstance(threads, bool) or not isinstance(threads, (int, np.integer)) or threads < 0:
        raise ValueError(f"threads = {threads!r} is invalid: allowed range is integers >= 0")

    shape = tuple(len(a) for a in axes.values()) + (len(zs),)
    n = int(np.prod(shape, dtype=np.int64))
    per = 8 * (12 + 8 + (12 * 8 if gradients else 0)) + 64  # result, design row, gradients
    need = n * per * 2  # the core's arrays and the Dataset's copies
    if need > MAX_BYTES or n > 50_000_000:
        raise ValueError(
            f"the map of {n} entries (shape {shape}) is too large: it needs about "
            f"{need / 1e9:.1f} GB for its results (limit {MAX_BYTES / 1e9:.1f} GB); "
            "split it or use fewer values"
        )
    opts = _core_options(options, window[1])
    if harmonics != 1:  # read by the core's map (absent: the single-harmonic balance)
        opts.harmonics = harmonics

    # the designs, row-major over (vary..., Zhat)
    base = {f: getattr(iso, f) for f in _ISO_FIELDS}
    grids = np.meshgrid(*axes.values(), zs, indexing="ij")
    rows = np.empty((n, len(_ISO_FIELDS) + 1))
    for k, f in enumerate(_ISO_FIELDS):
        rows[:, k] = grids[list(axes).index(f)].ravel() if f in axes else base[f]
    zflat = grids[-1].ravel()
    rows[:, -1] = zflat * rows[:, 3] if zname == "Zhat" else zflat
    for name in axes:  # validate every value up front (one message naming the parameter)
        for v in axes[name]:
            iso.replace(**{name: float(v)})

    if store is None:
        vals, status, grads, errors = _run(
            rows, window, opts, gradients, executor, progress, chunk_size, int(threads)
        )
    else:
        vals, status, grads, errors = _run_stored(
            store, rows, window, opts, gradients, executor, progress, chunk_size, int(threads)
        )

    coords: dict[str, Any] = {name: (name, a) for name, a in axes.items()}
    coords[zname] = (zname, zs)
    dims = list(axes) + [zname]
    if zname == "Zhat":
        coords["Z"] = (dims, rows[:, -1].reshape(shape)) if "a" in axes else (zname, zs * iso.a)
    data: dict[str, Any] = {}
    for m in names:
        j = _CORE_METRICS.index(m)
        arr = vals[:, j].reshape(shape)
        data[m] = (dims, arr, {"units": METRICS[m][0], "long_name": METRICS[m][1]})
    data["status"] = (dims, status.reshape(shape), {"meaning": str(STATUS)})
    if gradients:
        assert grads is not None
        iz = _CORE_PARAMS.index("Z")
        for m in names:
            if m == "slips":
                continue
            j = _CORE_METRICS.index(m)
            for name in axes:
                if name not in _CORE_PARAMS:  # static_load, payload_mismatch: not in the balance
                    g = np.where(np.isfinite(vals[:, j]), 0.0, np.nan)
                else:
                    g = grads[:, j, _CORE_PARAMS.index(name)].copy()
                if name == "a" and zname == "Zhat":  # Z = Zhat a moves with a
                    g = g + zflat * grads[:, j, iz]
                data[f"d_{m}_d_{name}"] = (
                    dims,
                    g.reshape(shape),
                    {"units": f"{METRICS[m][0]} per SI unit of {name}"},
                )
    attrs = {
        "iso": repr(iso),
        **{f"iso_{f}": float(getattr(iso, f)) for f in _ISO_FIELDS},
        "omega_min": window[0],
        "omega_max": window[1],
        "harmonics": harmonics,
        "qzsfric_version": _core.__version__,
    }
    ds = xr.Dataset(data, coords=coords, attrs=attrs)
    bad = int(np.sum(status != 0))
    if bad:
        first = errors[0][1] if errors else "see the status variable"
        warnings.warn(
            f"design_map: {bad} of {n} entries failed or stopped early (status != 0); "
            f"first: {first}",
            DesignWarning,
            stacklevel=2,
        )
    return ds


def _run(
    rows: NDArray[np.float64],
    window: tuple[float, float],
    opts: SimpleNamespace,
    gradients: bool,
    executor: Any,
    progress: bool,
    chunk_size: int | None,
    threads: int,
) -> tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.float64] | None, list[Any]]:
    n = len(rows)
    bar = _progress(n, progress)
    try:
        if executor is None:
            token = _core.CancelToken()
            out, shown = run_polled(
                lambda: _core.design_map(rows, window, opts, gradients, threads, token), token, bar
            )
            vals, status, grads, errors = out
            if bar is not None:
                bar.update(n - shown)
            return np.asarray(vals), np.asarray(status), _opt(grads), list(errors)
        if not hasattr(executor, "submit"):
            raise TypeError(
                "executor must be a concurrent.futures.Executor or None, "
                f"got {type(executor).__name__}"
            )
        workers = os.cpu_count() or 1
        size = chunk_size or max(1, math.ceil(n / (4 * workers)))
        od = vars(opts).copy()
        futs = {
            executor.submit(_map_chunk, rows[a : a + size], window, od, gradients, 1): a
            for a in range(0, n, size)
        }
        vals = np.full((n, len(_CORE_METRICS)), np.nan)
        status = np.full(n, -1, dtype=np.int64)
        grads = np.full((n, len(_CORE_METRICS), len(_CORE_PARAMS)), np.nan) if gradients else None
        errors: list[Any] = []
        with cancelling(futs) as finished:
            for fut in finished:
                a = futs[fut]
                v, s, g, e = fut.result()
                v = np.asarray(v)
                vals[a : a + len(v)] = v
                status[a : a + len(v)] = np.asarray(s)
                if grads is not None:
                    grads[a : a + len(v)] = np.asarray(g)
                errors.extend((a + i, msg) for i, msg in e)
                if bar is not None:
                    bar.update(len(v))
        errors.sort()
        return vals, status, grads, errors
    finally:
        if bar is not None:
            bar.close()


def _run_stored(
    store: str | os.PathLike[str],
    rows: NDArray[np.float64],
    window: tuple[float, float],
    opts: SimpleNamespace,
    gradients: bool,
    executor: Any,
    progress: bool,
    chunk_size: int | None,
    threads: int,
) -> tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.float64] | None, list[Any]]:
    """``_run`` chunk by chunk, each finished chunk written atomically into ``store``."""
    import hashlib
    import io
    import json
    import tempfile
    from pathlib import Path

    d = Path(store)
    if d.exists() and not d.is_dir():
        raise ValueError(f"store = {str(d)!r} is invalid: it is a file; allowed is a directory")
    d.mkdir(parents=True, exist_ok=True)
    n = len(rows)
    size = chunk_size or max(1, math.ceil(n / 20))
    h = hashlib.sha256(np.ascontiguousarray(rows).tobytes())
    h.update(json.dumps([window, sorted(vars(opts).items()), gradients, size]).encode())
    key = h.hexdigest()[:16]
    manifest = d / "manifest.json"
    if manifest.exists():
        try:
            old = json.loads(manifest.read_text())
        except (OSError, ValueError):
            old = {}
        if old.get("key") != key:
            raise ValueError(
                f"store = {str(d)!r} holds a map with other settings (key {old.get('key')} != "
                f"{key}); use another directory"
            )
    else:
        manifest.write_text(json.dumps({"key": key, "entries": n, "chunk_size": size}))

    def write(path: Path, data: bytes) -> None:
        fd, tmp = tempfile.mkstemp(dir=d, prefix=".tmp-", suffix=".npz")
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)

    m = len(_CORE_METRICS)
    vals = np.full((n, m), np.nan)
    status = np.full(n, -1, dtype=np.int64)
    grads = np.full((n, m, len(_CORE_PARAMS)), np.nan) if gradients else None
    errors: list[Any] = []
    bar = _progress(n, progress)
    try:
        for a in range(0, n, size):
            b = min(a + size, n)
            path = d / f"chunk_{a:09d}_{b:09d}.npz"
            chunk = None
            if path.exists():
                try:
                    with np.load(path, allow_pickle=False) as z:
                        chunk = {k: z[k] for k in z.files}
                    if len(chunk["vals"]) != b - a:
                        chunk = None
                except Exception:  # damaged: recompute, never trust
                    chunk = None
            if chunk is None:
                v, st, g, e = _run(
                    rows[a:b], window, opts, gradients, executor, False, None, threads
                )
                chunk = {
                    "vals": v,
                    "status": st,
                    "err_index": np.array([i for i, _ in e], dtype=np.int64),
                    "err_text": np.array([t for _, t in e], dtype=str),
                }
                if g is not None:
                    chunk["grads"] = g
                buf = io.BytesIO()
                np.savez(buf, **chunk)
                write(path, buf.getvalue())
            vals[a:b] = chunk["vals"]
            status[a:b] = chunk["status"]
            if grads is not None:
                grads[a:b] = chunk["grads"]
            errors.extend(
                (a + int(i), str(t))
                for i, t in zip(chunk["err_index"], chunk["err_text"], strict=True)
            )
            if bar is not None:
                bar.update(b - a)
    finally:
        if bar is not None:
            bar.close()
    return vals, status, grads, errors


def _opt(g: Any) -> NDArray[np.float64] | None:
    return None if g is None else np.asarray(g)
