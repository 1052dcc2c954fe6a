"""Tests written to kill the meaningful survivors of the mutation run (tools/mutation.sh;
docs/development/mutation.md lists every survivor and which test here kills it).

Each test checks a user-facing number against an independent computation (a closed form in
mpmath, scipy, a brute-force evaluation) at a tolerance far below the 1 % / sign / off-by-one
change a mutant makes, with the measured error and the margin stated next to the assertion.
The paper's isolator has kv = kh and L0 = 2 a, which hides swapped or dropped parameters, so
most tests use a deliberately asymmetric isolator.
"""

import mpmath as mp
import pytest
import qzsfric as qf

mp.mp.dps = 30

# No two parameters equal, no ratio a small integer: a swapped or dropped factor shows.
ODD = qf.Isolator(m=2.5, kv=3.0e4, kh=1.2e4, a=0.07, L0=0.13, slip_force=7.0, zeta=0.02)


def test_derived_quantities_of_an_asymmetric_isolator_match_closed_forms():
    m, kv, kh, a, L0, zeta = (mp.mpf(repr(v)) for v in (2.5, 3.0e4, 1.2e4, 0.07, 0.13, 0.02))
    # Closed forms (double rounding of a product/quotient/sqrt chain: a few ulp; 1e-14 is
    # 45 ulp of margin and 1e12 times below a 1 % mutant).
    assert ODD.c == pytest.approx(float(2 * zeta * mp.sqrt(kv * m)), rel=1e-14)
    assert ODD.omega_n == pytest.approx(float(mp.sqrt(kv / m)), rel=1e-14)
    assert ODD.f_n == pytest.approx(float(mp.sqrt(kv / m) / (2 * mp.pi)), rel=1e-14)
    assert ODD.delta == pytest.approx(float(L0 / a), rel=1e-14)
    assert ODD.gamma == pytest.approx(float(kh / kv), rel=1e-14)
    # k0 = kv + kh (1 - L0/a) = 3e4 - 1.2e4 * 6/7 = 19714.28...: cancellation-free here.
    assert ODD.k0 == pytest.approx(float(kv + kh * (1 - L0 / a)), rel=1e-14)
    assert not ODD.is_bistable
