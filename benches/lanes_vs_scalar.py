"""Lanes against the scalar path, run by run (issue 20's must-show; BENCHMARKS.md).

`pdl mc` integrates valve studies four runs to the lanes of a vector register; `pdl.simulate_valve`
integrates one run by itself, the scalar path. This script reads a `pdl mc --out` CSV of the fig7
tolerance study, runs every row again through the scalar path with the row's drawn parameters,
and prints, for every KPI and work counter in the CSV, the largest difference and how many runs
differ. The two paths are meant to agree to the bit (docs/model.md §13), so both are 0.

    pdl mc --samples 100000 --scenario fig7 --tol valve.ks=norm:10% --tol valve.ki=norm:5% \\
        --tol valve.x0=norm:±0.05mm --tol valve.rv=norm:1% --metric KPIS --out lanes.csv
    python benches/lanes_vs_scalar.py lanes.csv [PROCESSES]

The study must be of the default valve case (`--scenario fig7` or `valve`, no `--set`): the
scalar runs start from `pdl.Params()` with only the drawn parameters changed.
"""

import csv
import math
import sys
from multiprocessing import Pool
from typing import Dict, List

import pdl

KPIS = ["dp_final_mpa", "pw_final_mpa", "dp_lim_static_mpa", "settle_time_s", "overshoot_mpa",
        "openings", "seat_contacts", "modulation_period_s", "peak_opening_mm", "full_open_time_s",
        "throttle_time_s", "last_seat_s", "x_min_mm", "x_max_mm"]
COUNTERS = ["steps", "rejected", "rhs_evals"]
DRAWN = ["valve.ks", "valve.ki", "valve.x0", "valve.rv"]


def _number(text: object) -> float:
    return math.nan if text is None or text == "" else float(text)  # type: ignore[arg-type]


def differences(row: Dict[str, str]) -> Dict[str, float]:
    """|lanes − scalar| of every KPI and counter the row has (0 where both are NaN)."""
    params = pdl.Params()
    params.update({k: float(row[k]) for k in DRAWN if k in row})
    # One output sample: the KPIs are computed on the steps and events, not on the samples.
    run = pdl.simulate_valve(params, dt_out_s=1.5)
    scalar = {**run.summary, **run.stats}
    out = {}
    for key in KPIS + COUNTERS:
        if key not in row:
            continue
        a, b = _number(row[key]), _number(scalar.get(key))
        out[key] = 0.0 if a == b or (math.isnan(a) and math.isnan(b)) else abs(a - b)
    return out


def main(argv: List[str]) -> None:
    rows = [r for r in csv.DictReader(open(argv[1])) if r["status"] == "ok"]
    processes = int(argv[2]) if len(argv) > 2 else 2
    with Pool(processes) as pool:
        results = pool.map(differences, rows, chunksize=500)
    print(f"{len(rows)} runs")
    for key in KPIS + COUNTERS:
        diffs = [r[key] for r in results if key in r]
        if diffs:
            print(f"{key:22s} max |lanes - scalar| = {max(diffs):.3g}, runs differing: "
                  f"{sum(d != 0 for d in diffs)}")


if __name__ == "__main__":
    main(sys.argv)
