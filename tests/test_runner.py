"""The worker-thread runner of design_map and monte_carlo (qzsfric._runner): results and
progress, errors re-raised, Ctrl-C cancelling the token and handing over a partial result, and
the executor loop cancelling its pending futures."""

import concurrent.futures as cf
import threading
import time

import pytest
from qzsfric._runner import cancelling, run_polled


class Token:
    def __init__(self):
        self.n = 0
        self.cancelled = threading.Event()

    def done(self):
        return self.n

    def cancel(self):
        self.cancelled.set()


class Bar:
    def __init__(self):
        self.updates = []

    def update(self, k):
        self.updates.append(k)


def test_result_and_progress_follow_the_token():
    tok, bar = Token(), Bar()

    def call():
        for _ in range(5):
            tok.n += 1
            time.sleep(0.05)
        return "out"

    out, shown = run_polled(call, tok, bar)
    assert out == "out"
    # the bar advanced by exactly what it showed, never past the token's count
    assert sum(bar.updates) == shown <= 5 and all(k > 0 for k in bar.updates)
    assert run_polled(lambda: 7, tok, None)[0] == 7


def test_an_error_of_the_call_is_raised_in_the_caller():
    def call():
        raise ValueError("z = -1 is invalid")

    with pytest.raises(ValueError, match="z = -1"):
        run_polled(call, Token(), None)


def test_ctrl_c_cancels_the_token_and_hands_over_the_partial_result():
    # Ctrl-C arrives while the caller updates the bar (raised there, without a signal)
    tok, got = Token(), []

    class Interrupting(Bar):
        def update(self, k):
            raise KeyboardInterrupt

    def call():
        tok.n = 1
        # the core returns what it has when the token is cancelled
        assert tok.cancelled.wait(10.0)
        return "partial"

    with pytest.raises(KeyboardInterrupt):
        run_polled(call, tok, Interrupting(), got.append)
    assert tok.cancelled.is_set() and got == ["partial"]


def test_ctrl_c_in_the_executor_loop_cancels_the_pending_futures():
    # futures no executor runs: pending until cancelled; one already finished, and Ctrl-C
    # arrives while its result is handled
    futs = [cf.Future() for _ in range(4)]
    futs[0].set_result(1)
    with pytest.raises(KeyboardInterrupt), cancelling(futs) as finished:
        for fut in finished:
            assert fut.result() == 1
            raise KeyboardInterrupt
    assert [f.cancelled() for f in futs] == [False, True, True, True]
