"""Prints rust/src/ode/tableau8.rs: the DOP853 coefficients (Hairer's dop853.f, as tabulated in
scipy.integrate._ivp.dop853_coefficients), each to 17 significant digits (exact round trip).

    python tools/gen_dop853.py > rust/src/ode/tableau8.rs && cargo fmt
"""

from scipy.integrate._ivp import dop853_coefficients as d


def lit(x: float) -> str:
    r = repr(float(x))
    return r if ("." in r or "e" in r) else r + ".0"


def sparse(name: str, row, n: int) -> str:
    nz = [(j, row[j]) for j in range(n) if row[j] != 0.0]
    body = ", ".join(f"({j}, {lit(a)})" for j, a in nz)
    return f"pub const {name}: [(usize, f64); {len(nz)}] = [{body}];"


out = [
    "//! DOP853 coefficients (Hairer, Norsett & Wanner, Solving ODEs I, sec. II.10; the dop853.f",
    "//! code), as tabulated in scipy.integrate._ivp.dop853_coefficients, printed by",
    "//! tools/gen_dop853.py to 17 significant digits (each literal parses to the same double).",
    "//! Stages 0..11 step, stage 12 = f(t0 + h, y1) (FSAL), stages 13..15 the dense output.",
    "//! `A_i` lists the nonzero (j, a_ij) of stage i; B are the weights (= row 12 of A).",
    "",
    "#![allow(clippy::excessive_precision, clippy::unreadable_literal)]",
    "",
    f"pub const C: [f64; 16] = [{', '.join(lit(c) for c in d.C)}];",
]
for i in range(1, 16):
    if i != 12:
        out.append(sparse(f"A_{i}", d.A[i], i))
out.append(sparse("B", d.B, 12))
out.append(sparse("E3", d.E3, 13))
out.append(sparse("E5", d.E5, 13))
for r in range(d.D.shape[0]):
    out.append(sparse(f"D_{r}", d.D[r], 16))
print("\n".join(out))
