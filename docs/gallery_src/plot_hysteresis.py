"""
Hysteresis loops of the friction element
========================================

The steady force-deflection loops of the QZS-spring Jenkins element under relative motion
u = U sin(psi), below and above the slip deflection d.
"""

import matplotlib.pyplot as plt
import qzsfric as qf

iso = qf.Isolator.paper()
d = iso.slip_deflection
fig, ax = plt.subplots(figsize=(6, 4), constrained_layout=True)
for r in (0.8, 1.5, 3.0, 6.0):
    u, F = qf.hysteresis_loop(iso, r * d)
    ax.plot(u * 1e3, F, label=f"U = {r} d")
ax.set_xlabel("relative displacement u [mm]")
ax.set_ylabel("friction element force F [N]")
ax.legend()
ax.grid(alpha=0.3)
