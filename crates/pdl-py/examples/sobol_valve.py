"""Sobol sensitivity indices of the limited Δp of the fig7 valve over its manufacturing
tolerances, with SALib driving `pdl.evaluate` (pip install SALib).

The tolerances are those of the Monte Carlo in docs/studies.md: k_s ±10 %, K_i ±5 %,
x_0 ±0.05 mm, R_v ±1 %, each normal with 3σ at the tolerance. SALib's `norm` takes
[mean, standard deviation]. Run: python crates/pdl-py/examples/sobol_valve.py [N]
"""

import sys
from typing import Dict, List

import numpy as np

import pdl

NOMINAL = pdl.Params()
NAMES = ["valve.ks", "valve.ki", "valve.x0", "valve.rv"]
TOLERANCES = {"valve.ks": 0.10 * NOMINAL["valve.ks"], "valve.ki": 0.05 * NOMINAL["valve.ki"],
              "valve.x0": 0.05e-3, "valve.rv": 0.01 * NOMINAL["valve.rv"]}


def sobol_indices(n: int = 1024, seed: int = 1) -> Dict[str, List[float]]:
    """First-order and total Sobol indices of dp_final_mpa, with their 95 % half-widths."""
    from SALib import ProblemSpec

    sp = ProblemSpec({
        "names": NAMES,
        "bounds": [[NOMINAL[n_], TOLERANCES[n_] / 3.0] for n_ in NAMES],
        "dists": ["norm"] * len(NAMES),
        "outputs": ["dp_final_mpa"],
    })
    sp.sample_sobol(n, calc_second_order=False, seed=seed)
    sp.evaluate(lambda X: pdl.evaluate(X, NAMES, "fig7", "dp_final_mpa"))
    sp.analyze_sobol(calc_second_order=False, seed=seed)
    r = sp.analysis
    return {"S1": list(r["S1"]), "S1_conf": list(r["S1_conf"]), "ST": list(r["ST"]), "ST_conf": list(r["ST_conf"])}


def linearised_shares() -> List[float]:
    """Variance shares from the static law Δp = (K_i I − k_s (x_0 + x_m)) / A_s, A_s ∝ R_v²:
    for an additive (linear) model these are the first-order and total indices."""
    p = NOMINAL
    i = p["inputs.current_a.value"]
    a_s = np.pi * p["valve.rv"] ** 2 * np.cos(np.radians(p["valve.phi_deg"])) ** 2
    dp = (p["valve.ki"] * i - p["valve.ks"] * (p["valve.x0"] + p["valve.xm"])) / a_s
    grad = {"valve.ks": -(p["valve.x0"] + p["valve.xm"]) / a_s, "valve.ki": i / a_s,
            "valve.x0": -p["valve.ks"] / a_s, "valve.rv": -2.0 * dp / p["valve.rv"]}
    var = [(grad[n] * TOLERANCES[n] / 3.0) ** 2 for n in NAMES]
    return [v / sum(var) for v in var]


if __name__ == "__main__":
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 1024
    s = sobol_indices(n)
    lin = linearised_shares()
    print(f"Sobol indices of dp_final_mpa, fig7 valve, N = {n} ({n * (len(NAMES) + 2)} runs)")
    print(f"{'parameter':<10} {'S1':>8} {'±':>6} {'ST':>8} {'±':>6} {'linearised':>11}")
    for k, name in enumerate(NAMES):
        print(f"{name:<10} {s['S1'][k]:8.4f} {s['S1_conf'][k]:6.4f} {s['ST'][k]:8.4f} {s['ST_conf'][k]:6.4f} {lin[k]:11.4f}")
