"""The worker-thread runner shared by ``design_map`` and ``monte_carlo``: a core call on a
daemon thread with a progress bar fed from its cancel token, Ctrl-C cancelling it; and the
executor loop that cancels the pending futures on Ctrl-C."""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import threading
from collections.abc import Callable, Iterator
from typing import Any, TypeVar

T = TypeVar("T")


def run_polled(
    call: Callable[[], T],
    token: Any,
    bar: Any,
    on_interrupt: Callable[[T], None] | None = None,
) -> tuple[T, int]:
    """``call()`` on a daemon thread; returns its result and the count the bar was advanced by.

    Every 0.1 s the bar (None: no bar) advances to ``token.done()``. On Ctrl-C the token is
    cancelled and the thread joined (the core stops at its next poll); when ``call`` still
    returned (a partial result), ``on_interrupt`` gets it; then the KeyboardInterrupt goes on.
    An exception of ``call`` is re-raised in the calling thread.
    """
    box: dict[str, Any] = {}
    # An Event, not Thread.join: on Python 3.11 a join interrupted by Ctrl-C marks the thread
    # as stopped while it still runs, and the join after the cancel would not wait for it.
    finished = threading.Event()

    def work() -> None:
        try:
            box["out"] = call()
        except BaseException as exc:  # re-raised in the calling thread
            box["err"] = exc
        finally:
            finished.set()

    threading.Thread(target=work, daemon=True).start()
    shown = 0
    try:
        while not finished.wait(0.1):
            if bar is not None and token.done() > shown:
                bar.update(token.done() - shown)
                shown = token.done()
        if bar is not None and token.done() > shown:
            bar.update(token.done() - shown)
            shown = token.done()
    except KeyboardInterrupt:
        token.cancel()
        finished.wait()
        if on_interrupt is not None and "out" in box:
            on_interrupt(box["out"])
        raise
    if "err" in box:
        raise box["err"]
    return box["out"], shown


@contextlib.contextmanager
def cancelling(futures: Any) -> Iterator[Iterator[cf.Future[Any]]]:
    """``cf.as_completed(futures)``; on Ctrl-C inside the block every future is cancelled."""
    try:
        yield cf.as_completed(futures)
    except KeyboardInterrupt:
        for fut in futures:
            fut.cancel()
        raise
