"""Isolator parameters and the QZS spring, against independent evaluations."""

import dataclasses
import math

import mpmath as mp
import numpy as np
import pytest
import qzsfric as qf


def test_paper_defaults_and_derived_values():
    iso = qf.Isolator.paper()
    assert (iso.m, iso.kv, iso.kh, iso.a, iso.L0, iso.slip_force, iso.zeta) == (
        1.0,
        2e4,
        2e4,
        0.08,
        0.16,
        10.0,
        0.015,
    )
    assert iso.delta == 2.0 and iso.gamma == 1.0
    assert iso.k0 == 0.0  # exact QZS: gamma (1 - delta) + 1 = 0
    assert iso.c == pytest.approx(2 * 0.015 * math.sqrt(2e4), rel=1e-15)
    # The paper quotes f_n = 22.51 Hz (section 5).
    assert round(iso.f_n, 2) == 22.51
    assert iso.omega_n == pytest.approx(math.sqrt(2e4), rel=1e-15)


def test_variants_are_copies():
    iso = qf.Isolator.paper()
    qzs = iso.without_friction()
    lin = iso.linear()
    assert math.isinf(qzs.slip_force) and not qzs.has_friction and qzs.kh == iso.kh
    assert lin.kh == 0.0 and math.isinf(lin.slip_force)
    assert lin.c == iso.c and lin.m == iso.m and lin.kv == iso.kv
    assert iso.slip_force == 10.0  # unchanged
    with pytest.raises(dataclasses.FrozenInstanceError):
        iso.m = 2.0  # frozen
    assert iso.replace(zeta=0.0).zeta == 0.0


@pytest.mark.parametrize(
    "name,value,fragment",
    [
        ("m", 0.0, "0 < m"),
        ("kv", -1.0, "0 < kv"),
        ("kh", -1.0, "0 <= kh"),
        ("a", 0.0, "0 < a"),
        ("L0", -0.1, "0 <= L0"),
        ("zeta", -0.01, "0 <= zeta"),
        ("slip_force", 0.0, "0 < slip_force"),
        ("slip_force", math.nan, "0 < slip_force"),
        ("m", math.inf, "0 < m"),
        ("kv", math.nan, "kv"),
    ],
)
def test_invalid_parameters_name_parameter_value_and_range(name, value, fragment):
    with pytest.raises(ValueError) as ei:
        qf.Isolator.paper().replace(**{name: value})
    msg = str(ei.value)
    assert msg.startswith(f"{name} = ") and fragment in msg and "allowed range" in msg


def test_type_errors():
    with pytest.raises(TypeError, match="m must be a real number"):
        qf.Isolator(m="heavy")
    with pytest.raises(TypeError, match="unknown Isolator parameter"):
        qf.Isolator.paper().replace(mass=2.0)


def _g_mp(s, iso):
    s = mp.mpf(s)
    return (iso.kv + iso.kh * (1 - mp.mpf(iso.L0) / mp.sqrt(s * s + mp.mpf(iso.a) ** 2))) * s


GEOMS = [
    qf.Isolator.paper(),
    qf.Isolator(kv=3e4, kh=1e4, a=0.05, L0=0.11),
    qf.Isolator(kv=1e3, kh=5e3, a=0.2, L0=0.5),
]


@pytest.mark.parametrize("iso", GEOMS)
def test_spring_force_against_mpmath(iso):
    # 60-digit reference (the textbook form cancels by (s/a)^2 = 1e-18 at the smallest s, so
    # 60 digits leave > 40); double precision should give ~1e-16 relative, allow 4e-16 * (a few
    # operations) -> 2e-15. Small s included: at exact QZS g ~ s^3 and the textbook form
    # (kv + kh(1 - L0/r)) s would lose all digits there in double precision.
    s = np.concatenate([-np.geomspace(1e-9, 10, 40), np.geomspace(1e-9, 10, 40)]) * iso.a
    g = iso.spring_force(s)
    with mp.workdps(60):
        ref = np.array([float(_g_mp(v, iso)) for v in s])
    assert np.all(np.abs(g - ref) <= 2e-15 * np.abs(ref)), np.max(np.abs(g / ref - 1))
    assert iso.spring_force(0.0) == 0.0 and isinstance(iso.spring_force(0.1), float)


@pytest.mark.parametrize("iso", GEOMS)
def test_stiffness_is_the_derivative_of_the_force(iso):
    # mpmath numerical derivative of the 30-digit force (this is what exposes the eq (6) typo,
    # exponent 3/4 instead of 3/2).
    s = np.linspace(-3, 3, 61) * iso.a
    k = iso.stiffness(s)
    with mp.workdps(40):
        ref = np.array([float(mp.diff(lambda x: _g_mp(x, iso), mp.mpf(v))) for v in s])
    scale = np.maximum(np.abs(ref), 1e-12 * iso.kv)
    assert np.all(np.abs(k - ref) <= 1e-14 * scale + 1e-15 * iso.kv)
    # The printed eq (6) differs by O(kh) away from s = 0:
    typo = iso.kv + iso.kh * (1 - iso.L0 * iso.a**0.5 / (s**2 + iso.a**2) ** 0.75)
    if iso.kh > 0:
        assert np.max(np.abs(typo - ref)) > 0.01 * iso.kh


def test_spring_vectorised_shapes():
    iso = qf.Isolator.paper()
    s = np.linspace(-0.1, 0.1, 12).reshape(3, 4)
    assert iso.spring_force(s).shape == (3, 4) and iso.stiffness(s).shape == (3, 4)
    assert iso.spring_force([0.01, 0.02]).shape == (2,)


def test_bistable_geometry_is_flagged():
    iso = qf.Isolator(L0=0.2)  # kv + kh(1 - L0/a) = 2e4 - 1.5 * 2e4 < 0
    assert iso.is_bistable
    with pytest.raises(ValueError, match="bistable"):
        _ = iso.slip_deflection
    # Without friction the spring is usable, and its force is non-monotone near 0.
    assert iso.spring_force(0.001) < 0 < iso.spring_force(0.2)
