"""A small γ sweep from Python: three tensile tests of the small bundle,
their stress–strain curves in one figure, and a table of the results.

usage: python gamma_sweep.py [OUT_DIR]   (writes OUT_DIR/gamma_sweep.png)
"""
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import cntdem  # noqa: E402

out = Path(sys.argv[1] if len(sys.argv) > 1 else "runs/gamma-sweep")
fig, ax = plt.subplots(figsize=(7, 4.5))
print(f"{'γ':>5} {'E (GPa)':>9} {'σ_c (GPa)':>10} {'ε_c (%)':>8}")
for gamma in [0.0, 0.2, 0.5]:
    cfg = cntdem.Config.preset("small")
    cfg["crosslinks.gamma"] = gamma
    run = cntdem.tension(cfg, out=out / f"g{gamma}", force=True, progress=False)
    c, s = run.stress_strain, run.summary
    ax.plot(c["strain_percent"], c["stress_GPa"], label=f"γ = {gamma}")
    ax.plot(s["eps_c_percent"], s["sigma_c_GPa"], "ko", ms=4)
    print(f"{gamma:5.1f} {s['E_GPa']:9.2f} {s['sigma_c_GPa']:10.3f} {s['eps_c_percent']:8.3f}")
ax.set(xlabel="strain (%)", ylabel="stress (GPa)", title="Small bundle, cross-link density sweep (peaks marked)")
ax.legend()
fig.tight_layout()
fig.savefig(out / "gamma_sweep.png", dpi=120)
print(f"figure: {out / 'gamma_sweep.png'}")
