"""Overhead of the Python front end: pdl.monte_carlo against `pdl mc` on the same study, and
pdl.evaluate on 10^4 rows. Run from the repository root after building both (BENCHMARKS.md)."""
import subprocess, time, statistics, sys
import pdl
tol = {"valve.ks": "norm:10%", "valve.ki": "norm:5%", "valve.x0": "norm:±0.05mm", "valve.rv": "norm:1%"}
N = 20000
args = ["./target/release/pdl", "mc", "--samples", str(N), "--scenario", "fig7", "--progress", "off"] + sum((["--tol", f"{k}={v}"] for k, v in tol.items()), [])
cli, py = [], []
for rep in range(5):
    t0 = time.perf_counter(); subprocess.run(args, check=True, capture_output=True); cli.append(time.perf_counter() - t0)
    t0 = time.perf_counter(); pdl.monte_carlo(tol, samples=N, scenario="fig7"); py.append(time.perf_counter() - t0)
f = lambda xs: f"min {min(xs):.3f} / median {statistics.median(xs):.3f} / max {max(xs):.3f} s = {N/statistics.median(xs):.0f} runs/s"
print("CLI   ", f(cli)); print("Python", f(py)); print(f"Python/CLI median {statistics.median(py)/statistics.median(cli):.3f}")
import numpy as np
X = np.column_stack([np.linspace(300, 380, 10000), np.full(10000, 13.15)])
ev = []
for rep in range(5):
    t0 = time.perf_counter(); pdl.evaluate(X, ["ks", "ki"], "fig7"); ev.append(time.perf_counter() - t0)
print("evaluate 1e4 rows", f(ev).replace(str(N), "1e4"), f"= {1e4/statistics.median(ev):.0f} rows/s")
