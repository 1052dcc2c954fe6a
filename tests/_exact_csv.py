"""Read the CSV files qzsfric writes with every double back bit for bit.

pandas before 3.1 needs ``float_precision="round_trip"`` for that (its default converter can be
one ulp off); from 3.1 every mode uses the exact converter and the argument is deprecated.
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

_EXACT = (
    {}
    if tuple(int(p) for p in pd.__version__.split(".")[:2]) >= (3, 1)
    else {"float_precision": "round_trip"}
)


def read_csv(path: str | Path, **kwargs) -> pd.DataFrame:
    """``pandas.read_csv`` reading doubles exactly."""
    return pd.read_csv(path, **_EXACT, **kwargs)
