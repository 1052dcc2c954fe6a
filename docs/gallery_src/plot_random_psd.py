"""
Response PSD under white noise
==============================

Four 10-second records of 0.1 g^2/Hz white-noise base acceleration (1-500 Hz): the mean
absolute-acceleration PSD of the mass and its spread over the records, against the input level.
"""

import matplotlib.pyplot as plt
import qzsfric as qf

iso = qf.Isolator.paper()
S0 = qf.g2_per_hz(0.1)
mc = qf.monte_carlo(iso, 4, S0, duration=10.0, seed=0, transient=1.0, progress=False)

fig, ax = plt.subplots(figsize=(6.4, 4.4), constrained_layout=True)
mc.plot(ax=ax, label=f"response, RMS {mc.rms_mean / qf.G0:.2f} g")
ax.axhline(S0, ls="--", c="k", label="input S0")
ax.legend()
