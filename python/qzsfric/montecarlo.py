"""Random-excitation Monte Carlo campaigns: in-process on all cores, or over any
``concurrent.futures.Executor`` (e.g. a Dask ``distributed`` client's executor), with progress,
prompt Ctrl-C and atomic checkpoint/resume.

Every run is a pure function of (isolator, excitation, numerics, seed, run index): the noise
stream of run i depends only on (seed, i), each run is integrated and its Welch PSD accumulated
in one thread, and statistics over runs are reduced in run order in numpy. So results are bit
for bit the same whatever the executor, the chunking or the thread count.
"""

from __future__ import annotations

import concurrent.futures as cf
import hashlib
import json
import math
import os
import tempfile
import warnings
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from . import _core
from ._runner import cancelling, run_polled
from .isolator import Isolator
from .random import _check_noise, _default_nperseg, _positive, _seed
from .timedomain import _Parallel, _warn_if_sliding

__all__ = ["MonteCarloResult", "MonteCarloWarning", "monte_carlo"]

_F = NDArray[np.float64]

#: Per-run arrays returned by a chunk, in this order.
_RUN_FIELDS = (
    "rms_acc",
    "mean_acc",
    "rms_u",
    "max_abs_u",
    "slip_fraction",
    "events",
    "accepted_steps",
    "rejected_steps",
)

#: Per-run slider outputs of a chunk: the net slip over the statistics window and the slider
#: position at the samples nearest 1/4, 1/2, 3/4 of the run and at its end [m].
_SLIP_FIELDS = ("drift", "w_q1", "w_q2", "w_q3", "w_end")
_ALL_FIELDS = _RUN_FIELDS + _SLIP_FIELDS


class MonteCarloWarning(UserWarning):
    """A campaign stopped before all runs finished (interrupt); the result holds those that did."""


@dataclass(frozen=True)
class _Config:
    params: tuple[float, ...]
    S0: float
    band: tuple[float, float]
    duration: float
    fs: float
    seed: int
    nperseg: int
    noverlap: int
    rtol: float
    atol: float
    transient: float

    @property
    def iso(self) -> Isolator:
        """The isolator of ``params`` (its fields in order)."""
        return Isolator(*self.params)

    def key(self) -> str:
        blob = json.dumps(asdict(self), sort_keys=True).encode()
        return hashlib.sha256(blob).hexdigest()[:16]


def _run_chunk(
    cfg: _Config, start: int, stop: int, threads: int = 0, lanes: int = 4
) -> dict[str, Any]:
    """Runs [start, stop) of a campaign (module-level so that executors can pickle it)."""
    out = _core.mc_chunk(cfg.iso, cfg, (start, stop), _Parallel(threads, lanes))
    return _chunk_dict(out, start, stop)


def _chunk_dict(out: _core.McChunk, start: int, stop: int) -> dict[str, Any]:
    d: dict[str, Any] = {
        "start": start,
        "stop": stop,
        "f": out.f,
        "psd": out.psd,
        "segments": out.segments,
        "completed": out.completed,
    }
    for name in _ALL_FIELDS:
        d[name] = getattr(out, name)
    return d


@dataclass
class MonteCarloResult:
    """Statistics of a campaign of independent random-excitation runs.

    Attributes
    ----------
    f : array [Hz]
        Frequencies of the Welch PSDs.
    psd_mean, psd_std : array [(m/s^2)^2/Hz]
        Mean and sample standard deviation over runs of each run's Welch PSD of the absolute
        acceleration of the mass (std is NaN with one run).
    psd_runs : array, shape (runs, len(f))
        Each run's PSD, in run order.
    rms : array [m/s^2]
        RMS absolute acceleration of each run (after ``transient``).
    rms_mean, rms_std : float [m/s^2]
    slip_fraction : array [-]
        Fraction of time the contact slipped, per run.
    event_rate : array [1/s]
        Stick/slip switches per simulated second, per run.
    drift : array [m]
        Net slip of the slider over the statistics window (after ``transient``), per run
        (negative = the payload sank). With a static load the payload ratchets down.
    sink_rate : array [m/s]
        ``drift`` divided by the length of the statistics window, per run.
    sink_rate_mean, sink_rate_std : float [m/s]
        Mean and sample standard deviation over runs of ``sink_rate``.
    wander_times : array [s]
        Times of the samples nearest 1/4, 1/2, 3/4 of each run and of its last sample.
    wander : array, shape (runs, 4) [m]
        Slider position w at ``wander_times`` per run (w = 0 at t = 0). The slider has no
        restoring force, so it wanders under random excitation even without static load.
    wander_std_at : array [m]
        Spread (sample standard deviation over runs) of w at ``wander_times``: its growth with
        time (about sqrt(t) for a free random walk, linear for a ratchet).
    wander_std : float [m]
        ``wander_std_at[-1]``: the spread of the slider position at the end of the runs.
    runs : array of int
        Run indices held (all of 0..n_runs-1 unless interrupted).
    status : str
        "complete" or "interrupted"; ``message`` says more.
    """

    f: _F
    psd_runs: _F
    rms: _F
    mean_acc: _F
    rms_u: _F
    max_abs_u: _F
    slip_fraction: _F
    event_rate: _F
    accepted_steps: NDArray[np.int64]
    runs: NDArray[np.int64]
    n_runs: int
    config: dict[str, Any]
    status: str = "complete"
    message: str = ""
    extra: dict[str, Any] = field(default_factory=dict)
    drift: _F = field(default_factory=lambda: np.zeros(0))
    stat_duration: float = math.nan
    wander_times: _F = field(default_factory=lambda: np.zeros(0))
    wander: _F = field(default_factory=lambda: np.zeros((0, 4)))

    @property
    def sink_rate(self) -> _F:
        return self.drift / self.stat_duration

    @property
    def sink_rate_mean(self) -> float:
        return float(self.sink_rate.mean()) if len(self.runs) else math.nan

    @property
    def sink_rate_std(self) -> float:
        return float(self.sink_rate.std(ddof=1)) if len(self.runs) > 1 else math.nan

    @property
    def wander_std_at(self) -> _F:
        if len(self.runs) < 2:
            return np.full(len(self.wander_times), np.nan)
        return self.wander.std(axis=0, ddof=1)

    @property
    def wander_std(self) -> float:
        return float(self.wander_std_at[-1]) if len(self.wander_times) else math.nan

    @property
    def psd_mean(self) -> _F:
        return self.psd_runs.mean(axis=0) if len(self.runs) else np.full_like(self.f, np.nan)

    @property
    def psd_std(self) -> _F:
        if len(self.runs) < 2:
            return np.full_like(self.f, np.nan)
        return self.psd_runs.std(axis=0, ddof=1)

    @property
    def rms_mean(self) -> float:
        return float(self.rms.mean()) if len(self.runs) else math.nan

    @property
    def rms_std(self) -> float:
        return float(self.rms.std(ddof=1)) if len(self.runs) > 1 else math.nan

    def to_dataframe(self) -> Any:
        """Per-run statistics as a pandas DataFrame (one row per run)."""
        import pandas as pd

        return pd.DataFrame(
            {
                "run": self.runs,
                "rms_acc": self.rms,
                "mean_acc": self.mean_acc,
                "rms_u": self.rms_u,
                "max_abs_u": self.max_abs_u,
                "slip_fraction": self.slip_fraction,
                "event_rate": self.event_rate,
                "accepted_steps": self.accepted_steps,
                "drift": self.drift,
                "sink_rate": self.sink_rate,
            }
        )

    def plot(self, ax: Any = None, label: str | None = None, band: bool = True) -> Any:
        """Mean PSD on log axes with a +-1 standard-deviation band over runs."""
        if ax is None:
            import matplotlib.pyplot as plt

            _, ax = plt.subplots(figsize=(6.4, 4.4), constrained_layout=True)
        m = self.f > 0
        (line,) = ax.loglog(self.f[m], self.psd_mean[m], label=label)
        if band and len(self.runs) > 1:
            lo = np.maximum(self.psd_mean - self.psd_std, self.psd_mean * 1e-3)
            ax.fill_between(
                self.f[m],
                lo[m],
                (self.psd_mean + self.psd_std)[m],
                color=line.get_color(),
                alpha=0.2,
                lw=0,
            )
        ax.set_xlabel("frequency [Hz]")
        ax.set_ylabel("acceleration PSD [(m/s^2)^2/Hz]")
        ax.grid(alpha=0.3, which="both")
        return ax


# -- checkpoint store ---------------------------------------------------------------------------
class _Store:
    """A directory of finished chunks: ``manifest.json`` (the config and the SHA-256 of every
    chunk) and one ``.npz`` per chunk, each written to a temporary file in the same directory
    and renamed into place (atomic on POSIX), so a killed campaign never leaves a half-written
    chunk that would be read back. A chunk whose bytes do not match its checksum (a truncated
    copy, a full disk) or that cannot be read is named in a :class:`MonteCarloWarning` and
    recomputed; runs are pure functions of their index, so the resumed campaign is bit for bit
    the uninterrupted one."""

    def __init__(self, path: str | os.PathLike[str], cfg: _Config, n_runs: int):
        self.dir = Path(path)
        if self.dir.exists() and not self.dir.is_dir():
            raise ValueError(
                f"store = {str(self.dir)!r} is invalid: it is an existing file; "
                "allowed is a directory (created if missing)"
            )
        try:
            self.dir.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise ValueError(
                f"store = {str(self.dir)!r} is invalid: cannot create the directory "
                f"({exc.strerror})"
            ) from exc
        self.key = cfg.key()
        self.manifest = self.dir / "manifest.json"
        self.meta: dict[str, Any] = {
            "key": self.key,
            "config": asdict(cfg),
            "format": 2,
            "chunks": {},
        }
        if self.manifest.exists():
            try:
                old = json.loads(self.manifest.read_text())
                if not isinstance(old, dict):
                    raise ValueError("not a JSON object")
            except (OSError, ValueError) as exc:
                raise ValueError(
                    f"store = {str(self.dir)!r}: its manifest.json is damaged ({exc}); "
                    "delete the manifest to recompute every chunk, or use another directory"
                ) from exc
            if old.get("key") != self.key:
                raise ValueError(
                    f"store = {str(self.dir)!r} holds a campaign with different settings "
                    f"(key {old.get('key')} != {self.key}); use another directory"
                )
            self.meta["chunks"] = dict(old.get("chunks", {}))
        else:
            self._write_manifest()

    def _write_manifest(self) -> None:
        self._atomic_write(self.manifest, json.dumps(self.meta, indent=2).encode())

    def _atomic_write(self, path: Path, data: bytes) -> None:
        fd, tmp = tempfile.mkstemp(dir=self.dir, prefix=".tmp-", suffix=path.suffix)
        try:
            with os.fdopen(fd, "wb") as fh:
                fh.write(data)
                fh.flush()
                os.fsync(fh.fileno())
            os.replace(tmp, path)
        except BaseException:
            if os.path.exists(tmp):
                os.unlink(tmp)
            raise

    def save(self, chunk: dict[str, Any]) -> None:
        if not chunk["completed"].all():
            return  # only fully finished chunks are checkpointed
        import io

        buf = io.BytesIO()
        np.savez(buf, **{k: np.asarray(v) for k, v in chunk.items()})
        data = buf.getvalue()
        name = f"chunk_{chunk['start']:09d}_{chunk['stop']:09d}.npz"
        # the chunk first, then its checksum: a crash in between leaves a chunk without an
        # entry, which load() recomputes
        self._atomic_write(self.dir / name, data)
        self.meta["chunks"][name] = hashlib.sha256(data).hexdigest()
        self._write_manifest()

    def _damaged(self, p: Path, why: str) -> None:
        warnings.warn(
            f"monte_carlo: store chunk {str(p)!r} is damaged ({why}; a truncated copy or a "
            "full disk?): its runs are recomputed and the chunk rewritten (the damaged file is "
            "kept as .damaged)",
            MonteCarloWarning,
            stacklevel=4,
        )
        self.meta["chunks"].pop(p.name, None)
        try:
            os.replace(p, p.with_name(p.name + ".damaged"))
        except OSError:
            pass

    def load(self) -> dict[int, dict[str, Any]]:
        """Finished runs by index (damaged chunks left out, with a warning)."""
        runs: dict[int, dict[str, Any]] = {}
        for p in sorted(self.dir.glob("chunk_*.npz")):
            try:
                data = p.read_bytes()
            except OSError as exc:
                self._damaged(p, f"cannot read it: {exc.strerror}")
                continue
            # a chunk without a checksum (a crash between writing it and the manifest, or a
            # store of format 1) is kept if it reads back whole (zip CRCs, every field)
            want = self.meta["chunks"].get(p.name)
            if want is not None and hashlib.sha256(data).hexdigest() != want:
                self._damaged(p, "its SHA-256 does not match manifest.json")
                continue
            try:
                import io

                with np.load(io.BytesIO(data), allow_pickle=False) as z:
                    chunk = {k: z[k] for k in z.files}
                start, stop = int(chunk["start"]), int(chunk["stop"])
                rows = {start + i: _row(chunk, i) for i in range(stop - start)}
                if not all(len(chunk[k]) == stop - start for k in _ALL_FIELDS):
                    raise ValueError("fields of unequal length")
            except Exception as exc:  # any unreadable content: recompute, never trust
                self._damaged(p, f"unreadable: {type(exc).__name__}")
                continue
            runs.update(rows)
            self.meta["chunks"][p.name] = hashlib.sha256(data).hexdigest()
        return runs


def _row(chunk: dict[str, Any], i: int) -> dict[str, Any]:
    r = {name: chunk[name][i] for name in _ALL_FIELDS}
    r["psd"] = chunk["psd"][i]
    r["f"] = chunk["f"]
    r["completed"] = bool(chunk["completed"][i])
    return r


def _progress(total: int, done: int, enabled: bool) -> Any:
    if not enabled:
        return None
    try:
        from tqdm.auto import tqdm
    except ImportError:  # pragma: no cover - tqdm is a dependency
        return None
    return tqdm(total=total, initial=done, unit="run", desc="monte_carlo", leave=False)


def monte_carlo(
    iso: Isolator,
    n_runs: int,
    S0: float,
    band: tuple[float, float] = (1.0, 500.0),
    duration: float = 100.0,
    fs: float = 5000.0,
    seed: int = 0,
    executor: cf.Executor | None = None,
    *,
    chunk_size: int | None = None,
    store: str | os.PathLike[str] | None = None,
    progress: bool = True,
    nperseg: int | None = None,
    noverlap: int | None = None,
    transient: float = 0.0,
    rtol: float = 1e-8,
    atol: float = 1e-12,
    threads: int | None = None,
    lanes: int = 4,
) -> MonteCarloResult:
    """Monte Carlo campaign of white-noise base excitation (section 5 of the paper).

    Each run ``i`` drives the isolator (starting at rest) with :func:`qzsfric.white_noise`
    ``(S0, band, duration, fs, seed, run=i)``, integrates it with the event-located stick-slip
    integrator and accumulates the Welch PSD (Hann, ``nperseg`` samples, ``noverlap``) and
    statistics of the absolute acceleration of the mass, streaming: memory per run is
    O(nperseg + noise block), not O(duration).

    Parameters
    ----------
    iso : Isolator
    n_runs : int
        Number of runs (>= 1).
    S0 : float
        One-sided base-acceleration PSD [(m/s^2)^2/Hz] (``qf.g2_per_hz(0.1)`` for 0.1 g^2/Hz).
    band, duration, fs, seed :
        As for :func:`qzsfric.white_noise` [Hz, s, Hz, -].
    executor : concurrent.futures.Executor, optional
        ``None`` runs in this process on all cores (Rust threads, GIL released). Otherwise chunks
        of runs are submitted to it (e.g. ``dask.distributed.Client(...).get_executor()`` or a
        ``ProcessPoolExecutor``); each chunk then runs single-threaded on its worker.
    chunk_size : int, optional
        Runs per chunk (the unit of work, progress and checkpointing).
    store : path, optional
        Directory for atomic per-chunk checkpoints; rerunning the same call resumes from it.
    progress : bool
        Show a tqdm progress bar.
    nperseg, noverlap : int, optional
        Welch segment (default about 1 Hz resolution) and overlap (default half).
    transient : float
        Seconds at the start of each run excluded from the statistics [s].
    rtol, atol : float
        Integrator tolerances.
    threads : int, optional
        Threads for in-process runs (default: all cores).
    lanes : int
        Runs interleaved on each thread: 1, 2, 4 (default) or 8. Each thread keeps ``lanes``
        runs in flight (ceil(runs / threads) when a chunk has fewer runs than
        ``threads * lanes``, so that every thread has work) and computes their
        Dormand-Prince steps together, which hides the latency of one run's sequential
        stages. Every run takes exactly the steps it takes alone, so results are bit-for-bit
        the same for any value; 1 is one run at a time.

    Returns
    -------
    MonteCarloResult
        On Ctrl-C the campaign stops within about 0.5 s and the runs finished so far are
        returned with ``status == "interrupted"`` (and a :class:`MonteCarloWarning`).
    """
    if not isinstance(iso, Isolator):
        raise TypeError(f"iso must be a qzsfric.Isolator, got {type(iso).__name__}")
    _warn_if_sliding(iso, stacklevel=3)
    if (
        isinstance(n_runs, bool)
        or not isinstance(n_runs, (int, np.integer))
        or not 1 <= n_runs <= 10**9
    ):
        raise ValueError(
            f"n_runs = {n_runs!r} is invalid: allowed range is integers 1 <= n_runs <= 1e9"
        )
    n_runs = int(n_runs)
    S0, fs, duration, (f_lo, f_hi) = _check_noise(S0, band, duration, fs)
    transient = _positive("transient", transient, "0 <= transient < duration [s]", zero_ok=True)
    if transient >= duration:
        raise ValueError(
            f"transient = {transient!r} is invalid: "
            f"allowed range is 0 <= transient < duration = {duration}"
        )
    n_stat = int(round((duration - transient) * fs))
    if nperseg is None:
        nperseg = _default_nperseg(fs, n_stat)
    if not isinstance(nperseg, (int, np.integer)) or not 8 <= nperseg <= n_stat:
        raise ValueError(
            f"nperseg = {nperseg!r} is invalid: allowed range is 8 <= nperseg <= "
            f"(duration - transient) * fs = {n_stat} samples "
            "(lengthen the duration or shorten nperseg)"
        )
    if noverlap is None:
        noverlap = int(nperseg) // 2
    if not isinstance(noverlap, (int, np.integer)) or not 0 <= noverlap < nperseg:
        raise ValueError(
            f"noverlap = {noverlap!r} is invalid: "
            f"allowed range is 0 <= noverlap < nperseg = {nperseg}"
        )
    for name, v in (("rtol", rtol), ("atol", atol)):
        _positive(name, v, f"0 < {name} < 1")
    seed = _seed(seed)
    if isinstance(lanes, bool) or lanes not in (1, 2, 4, 8):
        raise ValueError(f"lanes = {lanes!r} is invalid: allowed values are 1, 2, 4 or 8")
    if threads is None:
        threads = 0  # all cores
    if (
        isinstance(threads, bool)
        or not isinstance(threads, (int, np.integer))
        or not 0 <= threads <= 4096
    ):
        raise ValueError(
            f"threads = {threads!r} is invalid: allowed range is integers 0 (all) .. 4096"
        )
    if (
        executor is not None
        and not isinstance(executor, cf.Executor)
        and not hasattr(executor, "submit")
    ):
        raise TypeError(
            f"executor must be a concurrent.futures.Executor or None, got {type(executor).__name__}"
        )
    cfg = _Config(
        iso._params,
        S0,
        (f_lo, f_hi),
        duration,
        fs,
        seed,
        int(nperseg),
        int(noverlap),
        float(rtol),
        float(atol),
        transient,
    )

    workers = os.cpu_count() or 1
    if chunk_size is None:
        chunk_size = max(1, min(64, math.ceil(n_runs / (4 * workers))))
        if executor is None:
            # In process the progress bar follows finished runs (not chunks), so chunks only
            # bound the work lost to a crash when checkpointing: large chunks keep all threads
            # busy (one rayon pool per chunk, no tail per chunk).
            chunk_size = n_runs if store is None else max(4 * workers, math.ceil(n_runs / 20))
    if (
        isinstance(chunk_size, bool)
        or not isinstance(chunk_size, (int, np.integer))
        or chunk_size < 1
    ):
        raise ValueError(f"chunk_size = {chunk_size!r} is invalid: allowed range is integers >= 1")

    st = _Store(store, cfg, n_runs) if store is not None else None
    done: dict[int, dict[str, Any]] = {
        i: r for i, r in (st.load().items() if st else []) if i < n_runs
    }
    todo = []
    i = 0
    while i < n_runs:
        if i in done:
            i += 1
            continue
        j = i
        while j < n_runs and j not in done and j - i < chunk_size:
            j += 1
        todo.append((i, j))
        i = j

    bar = _progress(n_runs, len(done), progress)
    status, message = "complete", ""

    def accept(chunk: dict[str, Any]) -> None:
        for k in range(chunk["stop"] - chunk["start"]):
            if chunk["completed"][k]:
                done[chunk["start"] + k] = _row(chunk, k)
        if st is not None:
            st.save(chunk)
        if bar is not None:
            bar.update(int(chunk["completed"].sum()))

    try:
        if executor is None:
            token = _core.CancelToken()
            for start, stop in todo:
                out, shown = run_polled(
                    lambda a=start, b=stop: _core.mc_chunk(
                        iso, cfg, (a, b), _Parallel(threads, lanes), token
                    ),
                    token,
                    bar,
                    # Monte Carlo keeps the runs of a chunk cut short by Ctrl-C
                    lambda out, a=start, b=stop: accept(_chunk_dict(out, a, b)),
                )
                if bar is not None:  # accept() adds the chunk's runs again
                    bar.update(-shown)
                accept(_chunk_dict(out, start, stop))
        else:
            futures = {executor.submit(_run_chunk, cfg, a, b, 1, lanes): (a, b) for a, b in todo}
            with cancelling(futures) as finished:
                for fut in finished:
                    accept(fut.result())
    except KeyboardInterrupt:
        status = "interrupted"
        message = f"interrupted after {len(done)} of {n_runs} runs"
        warnings.warn(f"monte_carlo: {message}", MonteCarloWarning, stacklevel=2)
    finally:
        if bar is not None:
            bar.close()

    runs = np.array(sorted(done), dtype=np.int64)
    rows = [done[i] for i in runs]
    f = (
        rows[0]["f"]
        if rows
        else np.asarray(_core.welch(np.zeros(cfg.nperseg), fs, cfg.nperseg, cfg.noverlap)[0])
    )
    dur = duration - transient

    def col(name: str, dtype: Any = np.float64) -> Any:
        return np.array([r[name] for r in rows], dtype=dtype)

    return MonteCarloResult(
        f=np.asarray(f),
        psd_runs=np.array([r["psd"] for r in rows], dtype=np.float64).reshape(len(rows), len(f)),
        rms=col("rms_acc"),
        mean_acc=col("mean_acc"),
        rms_u=col("rms_u"),
        max_abs_u=col("max_abs_u"),
        slip_fraction=col("slip_fraction"),
        event_rate=col("events") / dur,
        accepted_steps=col("accepted_steps", np.int64),
        runs=runs,
        n_runs=n_runs,
        config=asdict(cfg),
        status=status,
        message=message,
        drift=col("drift"),
        stat_duration=_stat_duration(duration, transient, fs),
        wander_times=_wander_times(duration, fs),
        wander=np.array(
            [[r[k] for k in ("w_q1", "w_q2", "w_q3", "w_end")] for r in rows], dtype=np.float64
        ).reshape(len(rows), 4),
    )


def _stat_duration(duration: float, transient: float, fs: float) -> float:
    """Time from the first to the last sample of the statistics window [s] (as in the core:
    samples t = j/fs, j from ceil(transient fs) to round(duration fs) - 1)."""
    n = int(round(duration * fs))
    first = int(math.ceil(transient * fs))
    return (n - 1 - first) / fs


def _wander_times(duration: float, fs: float) -> _F:
    """Times of the quarter checkpoints of the core's slider record [s]."""
    n = int(round(duration * fs))
    return np.array([(max(-(-(k * n) // 4), 1) - 1) / fs for k in (1, 2, 3, 4)])
