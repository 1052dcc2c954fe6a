"""Fuzzing in a subprocess: >= 10,000 calls of the public API with random, hostile and extreme
arguments (tests/_fuzz_worker.py, hypothesis). Every call must return or raise a documented
exception; a crash (panic reaching Python, abort, segfault) or a hang fails the test.

A longer run: QZSFRIC_FUZZ_CALLS=200000 python -m pytest tests/test_fuzz.py
"""

import os
import subprocess
import sys
from pathlib import Path

WORKER = Path(__file__).with_name("_fuzz_worker.py")


def test_public_api_survives_hostile_arguments():
    n = int(os.environ.get("QZSFRIC_FUZZ_CALLS", "5000"))
    r = subprocess.run(
        [sys.executable, str(WORKER), str(n), "0"],
        capture_output=True,
        text=True,
        timeout=900,
        env={**os.environ, "QZSFRIC_FUZZ_SLOW": "10"},
    )
    tail = (r.stdout + r.stderr)[-3000:]
    assert r.returncode == 0, f"fuzz worker failed (exit {r.returncode}):\n{tail}"
    assert "SLOW" not in r.stdout, tail
    line = [x for x in r.stdout.splitlines() if x.startswith("calls ")][-1]
    calls = int(line.split()[1])
    assert calls >= 10_000, line
