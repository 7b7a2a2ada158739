#!/usr/bin/env python3
"""Work-precision of pdl against its peers, every solver on the same model, in one run.

- pdl (every method: rodas4, rosenbrock23, dp5, tsit5, bs3, dop853, auto) and the diffsol crate (BDF, ESDIRK34, TR-BDF2, Tsit45)
  come from `pdl-peers` (benches/peers/work_precision.rs): diffsol is driven on pdl's own
  right-hand side, analytic Jacobian and guard functions, with its own root finding.
- scipy `solve_ivp` (Radau, BDF, LSODA) and, when scikit-sundae is installed, SUNDIALS CVODE
  (BDF, Adams) run the valve model as written independently in `valve_scipy.py`, with terminal
  events and restarts, as a Python user would write it.

Errors are against pdl Rodas4 at rtol 1e-10 (itself cross-checked against diffsol BDF, ESDIRK34,
Tsit45 and scipy Radau at rtol 1e-10): the RMS of p_w(t) on a 1 ms grid, plus final Δp, lift-off times and, for the
braking run, the stopping distance. Times are per trajectory, min / median / max over repeats,
without output sampling for the Rust solvers (the error comes from a separate sampled run).

Usage (from the repository root, numpy + scipy [+ matplotlib, scikit-sundae] installed):
    cargo build --release -p pdl-cli -p pdl-benches --features pdl-benches/peers
    python benches/peers/work_precision.py --md wp.md --png docs/work_precision.png
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
import tomllib

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import valve_scipy  # noqa: E402  (the independent scipy model, next to this file)

RTOLS = [1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9]


def rust_rows(peers: str, case: str, repeats: int, reference_csv: str | None) -> tuple[list[dict], dict]:
    args = [peers, "--case", case, "--repeats", str(repeats)]
    if reference_csv:
        args += ["--reference-out", reference_csv]
    out = subprocess.run(args, check=True, capture_output=True, text=True).stdout
    rows, checks = [], []
    for line in out.splitlines():
        d = json.loads(line.replace("NaN", "null"))
        (checks if "reference_check" in d else rows).append(d)
    return rows, checks


def check_note(checks: list[dict], with_distance: bool) -> str:
    parts = []
    for c in checks:
        text = f"{c['reference_check']} {c['pw_rms_pa']:.2e} Pa"
        if with_distance and c.get("distance_m") is not None:
            text += f" and {c['distance_m']:.2e} m in stopping distance"
        parts.append(text)
    return "; ".join(parts)


def cvode_callbacks(valve, mode, guards):
    def rhs(tt, yy, yp):
        yp[:] = valve.rhs(tt, yy, mode)

    def events(tt, yy, out):
        for i, (g, _) in enumerate(guards):
            out[i] = g(tt, yy)

    return rhs, events


def simulate_cvode(valve: valve_scipy.Valve, method: str, rtol: float):
    """The valve in SUNDIALS CVODE (scikit-sundae): the same restarts and events as scipy's."""
    from sksundae.cvode import CVODE

    atol = rtol * np.array([valve.xm, valve.xm * 1e3, valve.seg_v[1], valve.seg_v[1]])
    grid = np.arange(0.0, valve.t_end + 0.5 * valve_scipy.GRID_DT_S, valve_scipy.GRID_DT_S)
    pw = np.full(grid.shape, np.nan)
    y = np.array([valve.xm, 0.0, 0.0, 0.0])
    mode = (valve_scipy.FREE, valve_scipy.CAPPED, 0)
    if valve.force(0.0, valve.xm, 0.0, valve_scipy.CAPPED, 0) >= 0.0:
        mode = (valve_scipy.FULL_OPEN, valve_scipy.CAPPED, 0)
    else:
        y[0] = valve.xm - valve.nudge
    pw[0] = valve.pw(y[2], mode[2])
    breakpoints = [b for b in valve.ramp[:2] if 0.0 < b < valve.t_end] + [valve.t_end]
    t = 0.0
    for t_stop in breakpoints:
        while t < t_stop:
            guards = valve.guards(mode)

            # CVODE counts the arguments, so the mode is bound by a closure, not a default.
            rhs, events = cvode_callbacks(valve, mode, guards)

            events.terminal = [True] * len(guards)
            events.direction = [-1] * len(guards)
            inside = grid[(grid > t) & (grid < t_stop)]
            tspan = np.concatenate(([t], inside, [t_stop]))
            solver = CVODE(rhs, method=method, rtol=rtol, atol=atol, max_num_steps=100000, max_step=1e-2,
                           eventsfn=events if guards else None, num_events=len(guards))
            res = solver.solve(tspan, y)
            if not res.success:
                raise RuntimeError(res.message)
            n_out = len(res.t) - (1 if res.status == 2 else 0)
            for tt, yy in zip(res.t[1:n_out], res.y[1:n_out]):
                k = int(round(tt / valve_scipy.GRID_DT_S))
                if abs(tt - k * valve_scipy.GRID_DT_S) < 1e-12:
                    pw[k] = valve.pw(yy[2], mode[2])
            if res.status == 2:
                k = int(np.flatnonzero(np.asarray(res.i_events).ravel())[0])
                t = float(res.t_events[0])
                y, mode = valve.reset(t, np.asarray(res.y_events[0]), mode, guards[k][1])
            else:
                t, y = t_stop, np.asarray(res.y[-1])
    return grid, pw


def python_rows(valve, reference: np.ndarray, rtols: list[float], repeats: int) -> tuple[list[dict], float]:
    def err(pw):
        return float(np.sqrt(np.nanmean((pw - reference) ** 2)))

    _, pw_tight, _ = valve_scipy.simulate(valve, "Radau", 1e-10)
    cross = err(pw_tight)
    runners = {f"scipy-{m.lower()}": (lambda m: lambda r: valve_scipy.simulate(valve, m, r)[1])(m)
               for m in ["Radau", "BDF", "LSODA"]}
    try:
        import sksundae  # noqa: F401

        for m in ["BDF", "Adams"]:
            runners[f"cvode-{m.lower()}"] = (lambda m: lambda r: simulate_cvode(valve, m, r)[1])(m)
    except ImportError:
        print("scikit-sundae not installed: CVODE left out", file=sys.stderr)
    rows = []
    for name, run in runners.items():
        for rtol in rtols:
            times, pw = [], None
            for _ in range(repeats):
                t0 = time.perf_counter()
                pw = run(rtol)
                times.append(time.perf_counter() - t0)
            times.sort()
            rows.append(dict(case="fig7", solver=name, rtol=rtol, pw_rms_pa=err(pw), t_min_s=times[0],
                             t_med_s=times[len(times) // 2], t_max_s=times[-1], repeats=repeats))
            print(f"  {name:18} {rtol:7.0e} err {rows[-1]['pw_rms_pa']:.3e} Pa  {times[0]*1e3:9.3f} ms", file=sys.stderr)
    return rows, cross


def pareto_front(runs: list[dict]) -> list[tuple[float, float]]:
    """pdl's best (error, median time) trade-offs: no other run is both as accurate and faster."""
    pts = sorted((r["pw_rms_pa"], r["t_med_s"]) for r in runs if r["pw_rms_pa"] > 0)
    front: list[tuple[float, float]] = []
    for e, t in pts:
        if not front or t < front[-1][1]:
            front.append((e, t))
    return front  # ascending error, descending time


def front_time_at(front: list[tuple[float, float]], err: float) -> float | None:
    """The front's time at `err`, interpolated linearly in log-log between its two neighbours."""
    if not front or err < front[0][0]:
        return None
    for (e0, t0), (e1, t1) in zip(front, front[1:]):
        if e0 <= err <= e1:
            w = (np.log(err) - np.log(e0)) / (np.log(e1) - np.log(e0))
            return float(np.exp(np.log(t0) + w * (np.log(t1) - np.log(t0))))
    return front[-1][1]


def matched(rows: list[dict]) -> list[dict]:
    """For every peer run: the fastest pdl run (median time) at least as accurate on p_w RMS, and
    pdl's Pareto front interpolated at the peer's error."""
    ok = [r for r in rows if "t_med_s" in r]
    pdl = [r for r in ok if r["solver"].startswith("pdl-")]
    front = pareto_front(pdl)
    out = []
    for r in ok:
        if r["solver"].startswith("pdl-"):
            continue
        better = [p for p in pdl if p["pw_rms_pa"] <= r["pw_rms_pa"]]
        if better:
            b = min(better, key=lambda p: p["t_med_s"])
            t_front = front_time_at(front, r["pw_rms_pa"])
            out.append(dict(peer=r, pdl=b, speedup=r["t_med_s"] / b["t_med_s"],
                            speedup_front=r["t_med_s"] / t_front if t_front else None))
    return out


def ms(s: float) -> str:
    return f"{s*1e3:.3g}" if s * 1e3 >= 1 else f"{s*1e3:.4f}"


def markdown(case: str, rows: list[dict], notes: list[str]) -> str:
    lines = [f"### {case}", ""] + notes + [""]
    solvers = list(dict.fromkeys(r["solver"] for r in rows))
    lines.append("| solver | " + " | ".join(f"rtol {r:.0e}" for r in RTOLS) + " |")
    lines.append("|---|" + "---|" * len(RTOLS))
    for s in solvers:
        cells = []
        for rtol in RTOLS:
            r = next((r for r in rows if r["solver"] == s and r["rtol"] == rtol), None)
            if r is None:
                cells.append("")
            elif "error" in r:
                cells.append("fails")
            else:
                cells.append(f"{r['pw_rms_pa']:.2g} Pa / {ms(r['t_med_s'])} ms")
        lines.append(f"| {s} | " + " | ".join(cells) + " |")
    lines += ["", "Each cell: RMS error of p_w(t) / median time per trajectory. Speed-up: the peer's median time over"
              " the fastest pdl run at least as accurate; on pdl's front: over pdl's Pareto front (best time for"
              " each error over all its methods and tolerances) interpolated log-log at the peer's error.", ""]
    lines.append("| peer run | error (Pa) | median (min-max) ms | fastest pdl run as accurate | error (Pa) | median ms | speed-up |"
                 " on pdl's front |")
    lines.append("|---|---|---|---|---|---|---|---|")
    for m in matched(rows):
        p, b = m["peer"], m["pdl"]
        front = f" {m['speedup_front']:.3g}× |" if m["speedup_front"] else " |"
        lines.append(f"| {p['solver']} {p['rtol']:.0e} | {p['pw_rms_pa']:.3g} | {ms(p['t_med_s'])} ({ms(p['t_min_s'])}-{ms(p['t_max_s'])})"
                     f" | {b['solver']} {b['rtol']:.0e} | {b['pw_rms_pa']:.3g} | {ms(b['t_med_s'])} | {m['speedup']:.3g}× |" + front)
    return "\n".join(lines) + "\n"


def plot(path: str, cases: dict[str, list[dict]]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(cases), figsize=(6.5 * len(cases), 5.2), squeeze=False)
    for ax, (case, rows) in zip(axes[0], cases.items()):
        for s in dict.fromkeys(r["solver"] for r in rows):
            pts = sorted((r["pw_rms_pa"], r["t_med_s"] * 1e3) for r in rows
                         if r["solver"] == s and "t_med_s" in r and r["pw_rms_pa"] > 0)
            if not pts:
                continue
            style = "-o" if s.startswith("pdl-") else ("--s" if s.startswith("diffsol") else ":^")
            ax.loglog([p[0] for p in pts], [p[1] for p in pts], style, label=s, ms=4)
        ax.set_xlabel("RMS error of p_w(t) against the reference (Pa)")
        ax.set_ylabel("time per trajectory (ms, median)")
        ax.set_title(case)
        ax.invert_xaxis()
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--peers", default=os.path.join("target", "release", "pdl-peers"))
    ap.add_argument("--pdl", default=os.path.join("target", "release", "pdl"))
    ap.add_argument("--repeats", type=int, default=20, help="repeats of each fig7 Rust run")
    ap.add_argument("--mild-repeats", type=int, default=3)
    ap.add_argument("--python-repeats", type=int, default=3)
    ap.add_argument("--python-rtols", default="1e-3,1e-4,1e-5,1e-6,1e-7,1e-8")
    ap.add_argument("--cases", default="fig7,mild")
    ap.add_argument("--md", help="write the tables here (Markdown)")
    ap.add_argument("--png", help="write the work-precision plot here")
    ap.add_argument("--json", help="write every measurement here")
    args = ap.parse_args()

    cases, md, checks = {}, [], {}
    tmp = tempfile.mkdtemp(prefix="pdl-wp-")
    if "fig7" in args.cases:
        ref_csv = os.path.join(tmp, "ref.csv")
        rows, check = rust_rows(args.peers, "fig7", args.repeats, ref_csv)
        reference = np.loadtxt(ref_csv, delimiter=",", skiprows=1)[:, 1]
        params = tomllib.loads(subprocess.run([args.pdl, "params"], check=True, capture_output=True, text=True).stdout)
        py_rows, cross = python_rows(valve_scipy.Valve(params), reference,
                                     [float(r) for r in args.python_rtols.split(",")], args.python_repeats)
        rows += py_rows
        checks["fig7"] = dict(diffsol=check, scipy_radau_1e10_pa=cross)
        cases["fig7 valve, 3.5 MPa (1.5 s)"] = rows
        md.append(markdown("fig7 valve, 3.5 MPa ramp, 140 mA (1.5 s)", rows, [
            f"Reference pdl Rodas4 rtol 1e-10. RMS differences of p_w from it: {check_note(check, False)};"
            f" scipy Radau 1e-10 {cross:.2e} Pa."]))
    if "mild" in args.cases:
        rows, check = rust_rows(args.peers, "mild", args.mild_repeats, None)
        checks["mild"] = dict(diffsol=check)
        cases["mild braking run (PDL, about 9.5 s)"] = rows
        md.append(markdown("mild braking run, PDL controller (19 states, 1 kHz ECU)", rows, [
            f"Reference pdl Rodas4 rtol 1e-10. Differences from it: {check_note(check, True)}."]))
    text = "\n".join(md)
    print(text)
    if args.md:
        with open(args.md, "w") as f:
            f.write(text)
    if args.png:
        plot(args.png, cases)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(dict(checks=checks, cases=cases), f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
