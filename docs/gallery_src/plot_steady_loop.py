"""
A stick-slip cycle in the time domain
=====================================

Event-located time integration at Omega = 0.155 (Table 1, Z = 0.055 a) until the response is
periodic, then one cycle: the friction element's force against the relative displacement, and
the slip w, constant while the contact sticks.
"""

import matplotlib.pyplot as plt
import numpy as np
import qzsfric as qf

iso = qf.Isolator.paper()
Z, omega = 0.055 * iso.a, 0.155 * iso.omega_n
T = 2 * np.pi / omega
traj = qf.simulate(iso, qf.harmonic_base(Z, omega), t_end=80 * T, fs_out=400 / T)
last = traj.t >= 79 * T

fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(8, 3.6), constrained_layout=True)
ax1.plot(traj.u[last] * 1e3, traj.force[last])
ax1.axhline(iso.slip_force, ls=":", c="k")
ax1.axhline(-iso.slip_force, ls=":", c="k")
ax1.set_xlabel("relative displacement u [mm]")
ax1.set_ylabel("element force F [N]")
ax2.plot((traj.t[last] - 79 * T) / T, traj.w[last] * 1e3, label="slip w")
ax2.plot((traj.t[last] - 79 * T) / T, traj.u[last] * 1e3, label="u")
ax2.set_xlabel("t / T")
ax2.set_ylabel("[mm]")
ax2.legend()
