"""Smoke test of an installed wheel (run by .ci/run in a fresh venv, from outside the checkout).

Checks that qzsfric is imported from the venv (not the source tree), that the compiled core
works, against a closed form, and that the packaged example configs are there.
"""

import math
import sys
from pathlib import Path

import numpy as np
import qzsfric as qf

here = Path(qf.__file__).resolve()
assert here.is_relative_to(Path(sys.prefix).resolve()), f"qzsfric imported from {here}"
examples = sorted(p.name for p in (here.parent / "_examples").glob("*.toml"))
assert {"frf.toml", "random.toml", "sweep.toml"} <= set(examples), examples

# Linear isolator: harmonic balance against the closed-form transmissibility.
iso = qf.Isolator.paper().linear()
r = qf.frf(iso, 1e-3, omega=(0.2 * iso.omega_n, 3.0 * iso.omega_n))
x = r.omega / iso.omega_n
q = 2 * iso.zeta * x
T = np.sqrt((1 + q**2) / ((1 - x**2) ** 2 + q**2))
err = float(np.max(np.abs(r.T_abs / T - 1)))
assert err < 1e-10, err  # 1.5e-14 measured in the test suite

# The friction element, stick-slip: f_c = (4 muN / pi)(1 - d/U) exactly.
iso = qf.Isolator.paper()
U = 3 * iso.slip_deflection
fs, fc = qf.fourier_coefficients(iso, U)
assert math.isclose(float(fc), 4 * iso.slip_force / math.pi * (2 / 3), rel_tol=1e-12)

print(f"wheel smoke test passed: qzsfric {qf.__version__} from {here.parent}, FRF error {err:.1e}")
