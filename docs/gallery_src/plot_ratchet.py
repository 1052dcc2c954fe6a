"""
The payload's ratchet and the ratchet-free amplitude
====================================================

The paper's isolator (Table 1) carrying its own weight through the friction contact
(static_load = m g = 9.81 N against slip_force = 10 N). Left: drift per cycle along the
frequency response at Z = 0.055 a by the seven-harmonic ratchet balance (unstable parts
dashed; 0 where the contact sticks, negative = sinking). Right: the largest base amplitude at
which no stable steady state slips, against the paper's amplitude range.
"""

import matplotlib.pyplot as plt
import numpy as np
import qzsfric as qf

iso = qf.Isolator.paper().with_deadweight()
Z = 0.055 * iso.a
window = (0.02 * iso.omega_n, 0.6 * iso.omega_n)
r = qf.frf(iso, Z, omega=window, harmonics=7, full_harmonics=True)

fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(9.6, 3.8), constrained_layout=True)
drift_mm = r.drift_per_cycle * 1e3
ax1.plot(r.Omega, np.where(r.stable, drift_mm, np.nan), c="C0", label="stable")
ax1.plot(r.Omega, np.where(r.stable, np.nan, drift_mm), "--", c="C0", lw=1, label="unstable")
ax1.axhline(0.0, c="0.6", lw=0.8)
ax1.set_xlabel(r"$\Omega = \omega / \omega_n$")
ax1.set_ylabel("drift per cycle [mm]")
ax1.set_title(r"$\hat Z = 0.055$, H = 7")
ax1.legend()

Om = np.linspace(0.02, 0.6, 300)
z_safe = qf.ratchet_free_amplitude(iso, Om * iso.omega_n) / iso.a
ax2.plot(Om, z_safe, c="C3", label="ratchet-free boundary")
ax2.axhspan(0.015, 0.065, color="0.9", label="paper's amplitudes")
ax2.set_xlabel(r"$\Omega = \omega / \omega_n$")
ax2.set_ylabel(r"$\hat Z = Z / a$")
ax2.set_ylim(0.0, 0.12)
ax2.legend()
plt.show()
