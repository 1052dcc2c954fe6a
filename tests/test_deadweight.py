"""The static load through the friction contact (deadweight) and the payload mismatch.

Independent references: the textbook spring force (kv + kh (1 - L0/sqrt(s^2 + a^2))) s solved
with scipy's brentq, its analytic derivative, and the model's sign convention
(static_load - slip_force <= g(s) <= static_load + slip_force while stuck).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import qzsfric as qf
from scipy.optimize import brentq


def g_textbook(iso: qf.Isolator, s: float) -> float:
    return (iso.kv + iso.kh * (1.0 - iso.L0 / math.sqrt(s * s + iso.a * iso.a))) * s


def k_textbook(iso: qf.Isolator, s: float) -> float:
    return iso.kv + iso.kh * (1.0 - iso.L0 * iso.a**2 / (s * s + iso.a**2) ** 1.5)


def g_inverse(iso: qf.Isolator, f: float) -> float:
    return brentq(lambda s: g_textbook(iso, s) - f, -10 * iso.a, 10 * iso.a, xtol=1e-16, rtol=1e-15)


def test_defaults_are_the_paper_model():
    iso = qf.Isolator.paper()
    assert iso.static_load == 0.0 and iso.payload_mismatch == 0.0
    d = iso.slip_deflection
    # Without static load the thresholds are exactly (-d, d): the same Newton root.
    assert iso.slip_thresholds == (-d, d)
    assert iso.rest_point == 0.0
    assert iso.rest_stiffness == 0.0  # exact QZS: k0 = 0
    assert iso.slip_margin == iso.slip_force
    assert iso.without_friction().slip_thresholds == (-math.inf, math.inf)


@pytest.mark.parametrize("L", [9.81, 0.5, 15.0, 25.0])
def test_slip_thresholds_solve_g_equals_static_load_minus_plus_slip_force(L):
    iso = qf.Isolator.paper().replace(static_load=L)
    s_dn, s_up = iso.slip_thresholds
    # brentq on the textbook g to 4 ulp; g is evaluated in a cancellation-free form in the
    # core, the textbook form loses up to ~1e-13 relative at these stretches: 1e-12 covers it.
    assert s_dn == pytest.approx(g_inverse(iso, L - iso.slip_force), rel=1e-12, abs=1e-16)
    assert s_up == pytest.approx(g_inverse(iso, L + iso.slip_force), rel=1e-12)
    assert s_dn < s_up
    # L < slip_force: s_dn < 0 is the nearer threshold; L > slip_force: both positive.
    assert (s_dn < 0) == (L < iso.slip_force)
    assert iso.slip_margin == pytest.approx(iso.slip_force - L, rel=0, abs=1e-15 * L)


def test_with_deadweight_is_m_g():
    iso = qf.Isolator.paper().replace(m=2.5)
    assert iso.with_deadweight().static_load == 2.5 * 9.81
    assert iso.with_deadweight(g=1.62).static_load == 2.5 * 1.62
    assert qf.Isolator.paper().with_deadweight().slip_margin == pytest.approx(0.19, abs=1e-13)
    with pytest.raises(ValueError, match=r"^g = -1.0 is invalid: allowed range is 0 <= g"):
        iso.with_deadweight(g=-1.0)


@pytest.mark.parametrize("dW", [0.5, -0.5, 3.0, -40.0])
def test_rest_point_and_its_stiffness(dW):
    iso = qf.Isolator.paper().with_deadweight().replace(payload_mismatch=dW)
    s = iso.rest_point
    assert s == pytest.approx(g_inverse(iso, -dW), rel=1e-12)
    assert np.sign(s) == -np.sign(dW)  # a heavier payload sits lower
    # Analytic derivative of the textbook g (no cancellation at these stretches: 1e-12).
    assert iso.rest_stiffness == pytest.approx(k_textbook(iso, s), rel=1e-12)
    assert iso.rest_omega_n == pytest.approx(math.sqrt(k_textbook(iso, s) / iso.m), rel=1e-12)
    assert iso.rest_stiffness > 0  # away from the QZS point the spring is stiff again


@pytest.mark.parametrize(
    "name, value, allowed",
    [
        ("static_load", -1.0, "0 <= static_load < inf [N]"),
        ("static_load", math.inf, "0 <= static_load < inf [N]"),
        ("static_load", math.nan, "0 <= static_load < inf [N]"),
        ("payload_mismatch", math.nan, "-inf < payload_mismatch < inf [N]"),
        ("payload_mismatch", -math.inf, "-inf < payload_mismatch < inf [N]"),
    ],
)
def test_bad_loads_are_one_line_value_errors(name, value, allowed):
    with pytest.raises(ValueError) as e:
        qf.Isolator.paper().replace(**{name: value})
    msg = str(e.value)
    assert "\n" not in msg
    assert msg == f"{name} = {value!r} is invalid: allowed range is {allowed}"


def test_bistable_rest_point_with_mismatch_is_refused():
    iso = qf.Isolator.paper().replace(L0=0.3, slip_force=math.inf, payload_mismatch=1.0)
    with pytest.raises(ValueError, match="rest point"):
        _ = iso.rest_point
    # the design payload keeps the geometric centre as its rest point
    assert iso.replace(payload_mismatch=0.0).rest_point == 0.0
