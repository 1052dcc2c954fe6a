"""Isolator parameters (Table 1 of the paper) and the QZS spring."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _core

__all__ = ["Isolator"]

# name -> (predicate on a float, allowed range text)
_RULES: dict[str, tuple[Any, str]] = {
    "m": (lambda v: math.isfinite(v) and v > 0, "0 < m < inf [kg]"),
    "kv": (lambda v: math.isfinite(v) and v > 0, "0 < kv < inf [N/m]"),
    "kh": (lambda v: math.isfinite(v) and v >= 0, "0 <= kh < inf [N/m]"),
    "a": (lambda v: math.isfinite(v) and v > 0, "0 < a < inf [m]"),
    "L0": (lambda v: math.isfinite(v) and v >= 0, "0 <= L0 < inf [m]"),
    "slip_force": (
        lambda v: not math.isnan(v) and v > 1e-100,
        "1e-100 < slip_force <= inf [N] (inf: no friction; smaller slip forces, subnormal ones "
        "included, can only end in a Zeno cascade of stick/slip events)",
    ),
    "zeta": (lambda v: math.isfinite(v) and v >= 0, "0 <= zeta < inf [-]"),
    "static_load": (lambda v: math.isfinite(v) and v >= 0, "0 <= static_load < inf [N]"),
    "payload_mismatch": (math.isfinite, "-inf < payload_mismatch < inf [N]"),
}

#: Standard gravity used by :meth:`Isolator.with_deadweight` (the paper's value) [m/s^2].
G_PAPER = 9.81


@dataclass(frozen=True)
class Isolator:
    """A QZS isolator with a dry-friction element (immutable; SI units).

    Parameters
    ----------
    m : float
        Isolated mass [kg].
    kv : float
        Vertical spring stiffness [N/m].
    kh : float
        Horizontal (pre-compressed) spring stiffness [N/m].
    a : float
        Length of the horizontal spring at equilibrium [m].
    L0 : float
        Free length of the horizontal spring [m].
    slip_force : float
        Slip force muN of the friction contact [N], 1e-100 < slip_force; ``math.inf`` for no
        friction.
    zeta : float
        Viscous damping ratio c / (2 sqrt(kv m)) [-].
    static_load : float
        Static force L carried by the friction contact at rest [N], >= 0 (default 0: the
        paper's model). The vertical spring's preload holds the design payload up, so its
        weight goes through the contact: the contact sticks while
        ``static_load - slip_force <= g(s) <= static_load + slip_force``. See
        :meth:`with_deadweight`.
    payload_mismatch : float
        Actual payload weight minus the design weight dW [N] (default 0). It acts on the mass
        as the constant force ``-dW`` in the relative coordinate, so the rest point moves to
        ``g(s_rest) = -dW`` (:attr:`rest_point`).

    The spring force is ``g(s) = (kv + kh (1 - L0/sqrt(s^2 + a^2))) s``; exact QZS (zero
    stiffness at the origin) means ``kv + kh (1 - L0/a) = 0``. A negative value makes the
    geometry bistable: functions that need a monotone spring (slip deflection, stick-slip
    Fourier coefficients) then raise ``ValueError`` saying so.

    Examples
    --------
    >>> iso = Isolator.paper()
    >>> round(iso.f_n, 2)
    22.51
    >>> iso.replace(slip_force=50.0).slip_force
    50.0
    """

    m: float = 1.0
    kv: float = 2e4
    kh: float = 2e4
    a: float = 0.08
    L0: float = 0.16
    slip_force: float = 10.0
    zeta: float = 0.015
    static_load: float = 0.0
    payload_mismatch: float = 0.0

    def __post_init__(self) -> None:
        for name, (ok, allowed) in _RULES.items():
            raw = getattr(self, name)
            if isinstance(raw, bool) or not isinstance(raw, (int, float, np.integer, np.floating)):
                raise TypeError(f"{name} must be a real number, got {type(raw).__name__} {raw!r}")
            v = float(raw)
            if not ok(v):
                raise ValueError(f"{name} = {v!r} is invalid: allowed range is {allowed}")
            object.__setattr__(self, name, v)

    # -- constructors -------------------------------------------------------------------------
    @classmethod
    def paper(cls) -> Isolator:
        """Table 1 of the paper: m = 1 kg, kv = kh = 2e4 N/m, a = 0.08 m, L0 = 0.16 m,
        slip force 10 N, zeta = 0.015 (delta = 2, gamma = 1: exact QZS)."""
        return cls()

    def replace(self, **changes: float) -> Isolator:
        """A copy with some parameters changed (validated)."""
        unknown = set(changes) - set(_RULES)
        if unknown:
            raise TypeError(
                f"unknown Isolator parameter(s) {sorted(unknown)}; known: {list(_RULES)}"
            )
        return dataclasses.replace(self, **changes)

    def without_friction(self) -> Isolator:
        """The QZS isolator: same springs and damper, slip force infinite (contact never slips)."""
        return self.replace(slip_force=math.inf)

    def linear(self) -> Isolator:
        """The linear spring-damper isolator: kh = 0, no friction, same m, kv and c."""
        return self.replace(kh=0.0, slip_force=math.inf)

    def with_deadweight(self, g: float = G_PAPER) -> Isolator:
        """A copy whose contact carries the payload's own weight: ``static_load = m g`` [N].

        Parameters
        ----------
        g : float
            Gravitational acceleration [m/s^2], 0 <= g < inf (default 9.81, the paper's).
        """
        if isinstance(g, bool) or not isinstance(g, (int, float, np.integer, np.floating)):
            raise TypeError(f"g must be a real number, got {type(g).__name__} {g!r}")
        if not (math.isfinite(float(g)) and g >= 0):
            raise ValueError(f"g = {float(g)!r} is invalid: allowed range is 0 <= g < inf [m/s^2]")
        return self.replace(static_load=self.m * float(g))

    # -- derived quantities -------------------------------------------------------------------
    @property
    def c(self) -> float:
        """Viscous damping coefficient c = 2 zeta sqrt(kv m) [N s/m]."""
        return 2.0 * self.zeta * math.sqrt(self.kv * self.m)

    @property
    def omega_n(self) -> float:
        """omega_n = sqrt(kv/m) [rad/s] (the paper's normalisation, eq 39)."""
        return math.sqrt(self.kv / self.m)

    @property
    def f_n(self) -> float:
        """f_n = omega_n / (2 pi) [Hz]."""
        return self.omega_n / (2.0 * math.pi)

    @property
    def delta(self) -> float:
        """delta = L0 / a [-]."""
        return self.L0 / self.a

    @property
    def gamma(self) -> float:
        """gamma = kh / kv [-]."""
        return self.kh / self.kv

    @property
    def k0(self) -> float:
        """Stiffness at the origin kv + kh (1 - L0/a) [N/m] (0 at exact QZS)."""
        return self.kv + self.kh * (1.0 - self.L0 / self.a)

    @property
    def is_bistable(self) -> bool:
        """True when k0 < 0 beyond rounding (-64 eps (kv + kh)): the spring force is not
        monotone (two stable equilibria). A k0 of a few ulp, as from L0 = a (1 + kv/kh), is QZS."""
        return self.k0 < -64 * 2.220446049250313e-16 * (self.kv + self.kh)

    @property
    def has_friction(self) -> bool:
        """True for a finite slip force."""
        return math.isfinite(self.slip_force)

    @property
    def slip_deflection(self) -> float:
        """Spring deflection d = g^-1(slip_force) at which the contact slips [m] (inf without
        friction). Raises ValueError for a bistable geometry with friction."""
        return _core.slip_deflection(self._params)

    # -- static load through the contact --------------------------------------------------------
    @property
    def slip_margin(self) -> float:
        """slip_force - static_load [N]: how much force the contact can still take towards the
        nearer (lower) threshold at the design rest point. <= 0: the payload slides."""
        return self.slip_force - self.static_load

    @property
    def slip_thresholds(self) -> tuple[float, float]:
        """Spring stretches (s_dn, s_up) [m] at which the contact slips:
        ``g(s_dn) = static_load - slip_force``, ``g(s_up) = static_load + slip_force``.

        (-d, d) without static load; ``(-inf, inf)`` without friction. Raises ValueError for a
        bistable geometry with friction (g not invertible)."""
        return _core.slip_thresholds(self._params)

    @property
    def rest_point(self) -> float:
        """Spring stretch at rest s_rest [m]: ``g(s_rest) = -payload_mismatch`` (0 at the design
        payload). Raises ValueError when it is not unique (bistable geometry with a mismatch)."""
        return _core.rest_point(self._params)

    @property
    def rest_stiffness(self) -> float:
        """Tangent stiffness of the spring at the rest point, dg/ds(s_rest) [N/m] (k0 at the
        design payload: 0 at exact QZS)."""
        return float(self.stiffness(self.rest_point))

    @property
    def rest_omega_n(self) -> float:
        """Small-motion natural frequency about the rest point with the contact stuck,
        sqrt(rest_stiffness / m) [rad/s] (0 at exact QZS and the design payload)."""
        return math.sqrt(max(self.rest_stiffness, 0.0) / self.m)

    @property
    def _params(
        self,
    ) -> tuple[float, float, float, float, float, float, float, float, float]:
        return (
            self.m,
            self.kv,
            self.kh,
            self.a,
            self.L0,
            self.slip_force,
            self.zeta,
            self.static_load,
            self.payload_mismatch,
        )

    # -- spring -------------------------------------------------------------------------------
    def spring_force(self, s: ArrayLike) -> NDArray[np.float64] | float:
        """QZS spring force g(s) [N] at deflection s [m] (vectorised).

        Evaluated as ``s (k0 + (kh L0/a) s^2 / (r (r + a)))``, r = sqrt(s^2 + a^2), which keeps
        full relative accuracy for small s at exact QZS."""
        return _vectorise(lambda x: _core.spring_force(self._params, x), s, "s")

    def stiffness(self, s: ArrayLike) -> NDArray[np.float64] | float:
        """Tangent stiffness dg/ds = kv + kh (1 - L0 a^2/(s^2 + a^2)^(3/2)) [N/m] (vectorised;
        the paper's eq 6 prints the exponent 3/4, a typo)."""
        return _vectorise(lambda x: _core.stiffness(self._params, x), s, "s")


def _as_array(x: ArrayLike, name: str) -> tuple[NDArray[np.float64], tuple[int, ...], bool]:
    try:
        arr = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{name} must be a float or an array of floats, got {x!r}") from exc
    return np.ascontiguousarray(arr.ravel()), arr.shape, arr.ndim == 0


def _vectorise(fn: Any, x: ArrayLike, name: str) -> Any:
    flat, shape, scalar = _as_array(x, name)
    out = np.asarray(fn(flat)).reshape(shape)
    return float(out) if scalar else out
