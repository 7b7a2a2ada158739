"""Lanes against the scalar path, run by run (issue 20's must-show; BENCHMARKS.md).

`pdl mc` integrates valve studies four runs to the lanes of a vector register; `pdl.simulate_valve`
integrates one run by itself, the scalar path. This script reads a `pdl mc --out` CSV of the fig7
tolerance study, runs every row again through the scalar path with the row's drawn parameters,
and prints, for every KPI and work counter in the CSV, the largest difference and how many runs
differ. The two paths are meant to agree to the bit (docs/model.md §13), so both are 0.

    pdl mc --samples 100000 --scenario fig7 --tol valve.ks=norm:10% --tol valve.ki=norm:5% \\
        --tol valve.x0=norm:±0.05mm --tol valve.rv=norm:1% --metric KPIS --out lanes.csv
    python benches/lanes_vs_scalar.py lanes.csv [PROCESSES [PARAMS.toml]]

The study must be of the default valve case (`--scenario fig7` or `valve`, no `--set`), or of
`--scenario valve --params PARAMS.toml` with the same file given here (its own inputs, say a
stepped current): the scalar runs start from `pdl.Params()` or that file, with only the drawn
parameters changed.
"""

import csv
import math
import sys
from multiprocessing import Pool
from typing import Dict, List, Optional, Tuple

import pdl

# The names come from the core: every valve summary key the CSV has (the run's wall time aside,
# which is not a result), and every parameter path the CSV has (the drawn ones).
KEYS = [name for name, _unit, _meaning in pdl.keys("valve") if name != "wall_s"]
PATHS = {path for path, _unit in pdl.Params.paths()}

# The study's `--params` file as TOML text, in every worker (None: the defaults).
_BASE: Optional[str] = None


def _set_base(text: Optional[str]) -> None:
    global _BASE
    _BASE = text


def _same(a: str, b: object) -> Tuple[bool, float]:
    """Whether the CSV cell `a` and the scalar run's value `b` agree, and by how much they
    differ if both are numbers."""
    try:
        x, y = float(a) if a != "" else math.nan, math.nan if b is None else float(b)
    except (TypeError, ValueError):
        return str(a) == str(b), math.nan
    if x == y or (math.isnan(x) and math.isnan(y)):
        return True, 0.0
    return False, abs(x - y)


def differences(row: Dict[str, str]) -> Dict[str, Tuple[bool, float]]:
    """For every summary key the row has: whether lanes and scalar agree, and |lanes − scalar|."""
    params = pdl.Params.from_toml_str(_BASE) if _BASE is not None else pdl.Params()
    params.update({k: float(v) for k, v in row.items() if k in PATHS})
    # One output sample: the KPIs are computed on the steps and events, not on the samples.
    scalar = pdl.simulate_valve(params, dt_out_s=1.5).summary
    return {key: _same(row[key], scalar.get(key)) for key in KEYS if key in row}


def main(argv: List[str]) -> None:
    rows = [r for r in csv.DictReader(open(argv[1])) if r["status"] == "ok"]
    processes = int(argv[2]) if len(argv) > 2 else 2
    base = open(argv[3]).read() if len(argv) > 3 else None
    with Pool(processes, initializer=_set_base, initargs=(base,)) as pool:
        results = pool.map(differences, rows, chunksize=500)
    print(f"{len(rows)} runs")
    for key in KEYS:
        cells = [r[key] for r in results if key in r]
        if cells:
            numeric = [d for _, d in cells if not math.isnan(d)]
            largest = f"{max(numeric):.3g}" if numeric else "-"
            print(f"{key:22s} max |lanes - scalar| = {largest}, runs differing: "
                  f"{sum(not same for same, _ in cells)}")


if __name__ == "__main__":
    main(sys.argv)
