"""
Transmissibility against the slip force
=======================================

Harmonic-balance transmissibility of the paper's isolator (Table 1) at base amplitude
Z = 0.055 a for three slip forces and without friction; unstable parts of each branch dashed.
A larger slip force keeps the element stuck longer (a higher, later peak) but cuts the
frictionless resonance that folds far to the right.
"""

import matplotlib.pyplot as plt
import numpy as np
import qzsfric as qf

iso = qf.Isolator.paper()
Z = 0.055 * iso.a
window = (0.02 * iso.omega_n, 0.6 * iso.omega_n)

fig, ax = plt.subplots(figsize=(6.4, 4.4), constrained_layout=True)
cases = [(f"{sf:g} N", iso.replace(slip_force=sf)) for sf in (5.0, 10.0, 20.0)]
cases.append(("no friction", iso.without_friction()))
for (label, variant), color in zip(cases, ["C0", "C1", "C2", "0.5"], strict=True):
    curve = qf.frf(variant, Z, omega=window)
    stable = curve.stable.astype(float)
    ax.plot(curve.Omega, np.where(stable == 1, curve.T_abs, np.nan), c=color, label=label)
    ax.plot(curve.Omega, np.where(stable == 1, np.nan, curve.T_abs), "--", c=color, lw=1)
ax.set_yscale("log")
ax.set_xlim(0.0, 0.6)
ax.set_xlabel(r"$\Omega = \omega / \omega_n$")
ax.set_ylabel("absolute transmissibility $|X_1|/Z$")
ax.grid(alpha=0.3)
ax.legend(title="slip force")
