#!/usr/bin/env python3
"""The fig7 3.5 MPa valve run in scipy's solve_ivp, side by side with pdl, at matched accuracy.

The model is written here a second time, independently of the Rust code, from docs/model.md:
the same equations, the same hybrid modes and resets, and the same parameters, read from
`pdl params` so that the two cannot drift apart. It is what a careful Python user would write:
solve_ivp with terminal events, restarted after every reset and at every input breakpoint, and
no hand-written Jacobian (Radau and LSODA difference it themselves).

For each method and rtol it measures the time per trajectory (best of --repeats) and the error
of pw(t) on a 1 ms grid against a pdl reference at rtol 1e-10; then, for each scipy run, the
cheapest pdl run that is at least as accurate, and the ratio of their times.

Usage (after `cargo build --release -p pdl-cli`):
    python3 benches/peers/valve_scipy.py [--pdl target/release/pdl] [--repeats 3] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time
import tomllib

import numpy as np
from scipy.integrate import solve_ivp

SEATED, FREE, FULL_OPEN = "seated", "free", "full_open"
THROTTLING, CAPPED = "throttling", "capped"
GRID_DT_S = 1e-3


def kinematic_viscosity(f: dict) -> float:
    """ν (m²/s) at f["temp_c"]: ASTM D341's Walther line through ν(−40 °C) and ν(100 °C)."""
    w = lambda nu: math.log10(math.log10(nu * 1e6 + 0.7))  # noqa: E731
    lt = lambda c: math.log10(c + 273.15)  # noqa: E731
    slope = (w(f["nu_100"]) - w(f["nu_m40"])) / (lt(100.0) - lt(-40.0))
    x = w(f["nu_m40"]) + slope * (lt(f["temp_c"]) - lt(-40.0))
    return (10 ** (10**x) - 0.7) * 1e-6


class Valve:
    """Inlet valve + caliper of docs/model.md, for the event contact model and either magnet."""

    def __init__(self, p: dict):
        v, f, c, inp = p["valve"], p["fluid"], p["caliper"], p["inputs"]
        if v["contact"] != "event" or v["restitution"] != 0.0:
            raise SystemExit("valve_scipy.py covers event contact with e = 0")
        if c["pv_table_m3_pa"]:
            raise SystemExit("valve_scipy.py covers the two-phase caliper law only")
        # The check valve in parallel (docs/model.md §2.3) is not modelled here: it stays shut
        # while the inlet rises, as in every run this peer is compared on.
        pm, cur = inp["pm_pa"], inp["current_a"]
        if pm["kind"] != "ramp" or cur["kind"] != "constant":
            raise SystemExit("valve_scipy.py covers a pressure ramp and a constant current")
        phi = math.radians(v["phi_deg"])
        cos_phi = math.cos(phi)
        d_m = 0.5 * (v["d1"] + v["d2"])
        self.a_s = math.pi * v["rv"] ** 2 * cos_phi**2
        self.a_slope = math.pi * d_m / v["rv"] * math.sqrt(v["rv"] ** 2 - d_m**2 / 4)
        self.a_bore = math.pi * v["d1"] ** 2 / 4
        self.xm = v["xm"]
        self.x_cap = min(self.a_bore / self.a_slope, self.xm)
        self.k = v["cd"] * math.sqrt(2 / f["rho"])
        nu = kinematic_viscosity(f)
        c_lam = 0.5 * f["rho"] * (v["re_cr"] * nu / v["cd"]) ** 2 * math.pi / 4
        self.c2 = c_lam**2
        self.floor2 = v["p_cr_floor"] ** 2
        self.k_flow = 2 * v["cd"] ** 2 * cos_phi
        self.rho_l = f["rho"] * v["damping_length"]
        self.ks, self.m = v["ks"], v["m"]
        # Damping from the fluid (docs/model.md §2.2): guide shear and displacement, constant,
        # plus the seat's squeeze film, B_sq = c / (x + x_r)^(3/2).
        mu = f["rho"] * nu
        d, length, gap, bore = v["armature_d"], v["armature_len"], v["guide_gap"], v["balance_bore_d"]
        solid = math.pi / 4 * (d * d - bore * bore)
        passage = math.pi * d * gap**3 / (12 * length) + math.pi * bore**4 / (128 * length)
        self.b = v["b"] + mu * (math.pi * d * length / gap + solid * solid / passage)
        squeeze = v["seat_film"] == "squeeze"
        r_c = v["rv"] * cos_phi
        self.b_squeeze = mu * 6 * math.sqrt(2) * math.pi**2 * r_c * v["rv"] ** 1.5 * math.sqrt(math.sin(phi)) if squeeze else 0.0
        self.x_rough = v["seat_roughness"] / math.sin(phi)
        self.spring_at_seat = v["ks"] * (v["x0"] + v["xm"])
        # The magnet (docs/model.md §2): K_i I + K_xv x, or K_i I (l_0 / (l_0 + x))².
        self.magnet = v["ki"] * cur["value"]
        self.kxv = v["kxv"]
        self.l0 = v["l0"] if v["magnet"] == "reluctance" else None
        self.leak = v["leak_area"]
        v_clear = c["aw"] * c["xwm"]
        self.seg_v = [0.0, v_clear]
        self.seg_p = [0.0, c["kwp"] * c["xwm"]]
        self.seg_s = [c["kwp"] / c["aw"], c["e_over_d"] / c["aw"]]
        self.ramp = (pm["t_start_s"], pm["t_end_s"], pm["from"], pm["to"])
        self.nudge = 1e-12 * self.xm
        self.t_end = inp["t_end_s"]

    def pm(self, t):
        t0, t1, a, b = self.ramp
        if t < t0:
            return a, 0.0
        if t >= t1:
            return b, 0.0
        slope = (b - a) / (t1 - t0)
        return a + slope * (t - t0), slope

    def pw(self, vw, seg):
        return self.seg_p[seg] + self.seg_s[seg] * (vw - self.seg_v[seg])

    def flow(self, area, dp):
        """q, dq/dA, dq/dΔp of the regularised orifice."""
        if area <= 0.0:
            return 0.0, 0.0, 0.0
        w2 = area * area
        t = w2 * (dp * dp + self.floor2) + self.c2
        t14 = t**-0.25
        t54 = t14 / t
        q = self.k * dp * area**1.5 * t14
        q_dp = self.k * area**1.5 * t54 * (w2 * (0.5 * dp * dp + self.floor2) + self.c2)
        q_a = self.k * dp * math.sqrt(area) * t54 * (t + 0.5 * self.c2)
        return q, q_a, q_dp

    def rhs(self, t, y, mode):
        core, zone, seg = mode
        pm, pm_dot = self.pm(t)
        pw = self.pw(y[2], seg)
        dp = pm - pw
        if core == SEATED:
            x, v, a, a_x = 0.0, 0.0, 0.0, 0.0
        elif core == FULL_OPEN:
            x, v, a, a_x = self.xm, 0.0, self.a_bore, 0.0
        else:
            x, v = y[0], y[1]
            if zone == THROTTLING:
                a, a_x = (self.a_slope * x, self.a_slope) if x > 0 else (0.0, 0.0)
            else:
                a, a_x = self.a_bore, 0.0
        q, q_a, q_dp = self.flow(a + self.leak, dp)
        if core != FREE:
            return np.array([0.0, 0.0, q, q])
        q_dot = q_a * a_x * v + q_dp * (pm_dot - self.seg_s[seg] * q)
        force = (
            -self.magnet_force(x)
            + self.spring_at_seat
            - self.ks * x
            + (self.a_s - self.k_flow * a) * dp
            - self.rho_l * q_dot
            - (self.b + self.b_squeeze / (max(x, 0.0) + self.x_rough) ** 1.5) * v
        )
        return np.array([v, force / self.m, q, q])

    def magnet_force(self, x):
        if self.l0 is None:
            return self.magnet + self.kxv * x
        return self.magnet * (self.l0 / (self.l0 + x)) ** 2

    def force(self, t, x, vw, zone, seg):
        return self.rhs(t, np.array([x, 0.0, vw, 0.0]), (FREE, zone, seg))[1] * self.m

    def zone_of(self, x):
        return THROTTLING if x < self.x_cap else CAPPED

    def guards(self, mode):
        """Event functions of a mode, each with its reset; events fire on + → − crossings."""
        core, zone, seg = mode
        out = []
        if seg > 0:
            out.append((lambda t, y: y[2] - self.seg_v[seg], "seg_down"))
        if seg + 1 < len(self.seg_v):
            out.append((lambda t, y: self.seg_v[seg + 1] - y[2], "seg_up"))
        if core == FREE:
            lo, hi = (0.0, self.x_cap) if zone == THROTTLING else (self.x_cap, self.xm)
            out.append((lambda t, y: y[0] - lo, "zone_lo"))
            out.append((lambda t, y: hi - y[0], "zone_hi"))
        elif core == SEATED:
            out.append((lambda t, y: -self.force(t, 0.0, y[2], THROTTLING, seg), "release"))
        else:
            out.append((lambda t, y: self.force(t, self.xm, y[2], CAPPED, seg), "release"))
        return out

    def reset(self, t, y, mode, which):
        core, zone, seg = mode
        y = y.copy()
        if which == "seg_down":
            return y, (core, zone, seg - 1)
        if which == "seg_up":
            return y, (core, zone, seg + 1)
        if which == "release" and core == SEATED:
            y[0], y[1] = self.nudge, 0.0
            return y, (FREE, THROTTLING, seg)
        if which == "release":
            y[0], y[1] = self.xm - self.nudge, 0.0
            return y, (FREE, self.zone_of(y[0]), seg)
        if which == "zone_lo" and zone == THROTTLING:  # seat impact, e = 0
            y[0], y[1] = 0.0, 0.0
            if self.force(t, 0.0, y[2], THROTTLING, seg) <= 0.0:
                return y, (SEATED, THROTTLING, seg)
            y[0] = self.nudge
            return y, (FREE, THROTTLING, seg)
        if which == "zone_lo":
            return y, (FREE, THROTTLING, seg)
        if which == "zone_hi" and zone == THROTTLING:
            return y, (FREE, CAPPED, seg)
        # full-open impact
        y[0], y[1] = self.xm, 0.0
        if self.force(t, self.xm, y[2], CAPPED, seg) >= 0.0:
            return y, (FULL_OPEN, CAPPED, seg)
        y[0] = self.xm - self.nudge
        return y, (FREE, self.zone_of(y[0]), seg)


def simulate(valve: Valve, method: str, rtol: float):
    """One trajectory; returns the 1 ms grid, pw on it and the number of RHS evaluations."""
    atol = rtol * np.array([valve.xm, valve.xm * 1e3, valve.seg_v[1], valve.seg_v[1]])
    grid = np.arange(0.0, valve.t_end + 0.5 * GRID_DT_S, GRID_DT_S)
    pw = np.full(grid.shape, np.nan)
    y = np.array([valve.xm, 0.0, 0.0, 0.0])
    mode = (FREE, CAPPED, 0)
    if valve.force(0.0, valve.xm, 0.0, CAPPED, 0) >= 0.0:
        mode = (FULL_OPEN, CAPPED, 0)
    else:
        y[0] = valve.xm - valve.nudge
    breakpoints = [b for b in valve.ramp[:2] if 0.0 < b < valve.t_end] + [valve.t_end]
    t, nfev, gi = 0.0, 0, 0
    for t_stop in breakpoints:
        while t < t_stop:
            guards = valve.guards(mode)
            events = []
            for g, _ in guards:
                def ev(tt, yy, g=g):
                    return g(tt, yy)
                ev.terminal, ev.direction = True, -1
                events.append(ev)
            sol = solve_ivp(
                lambda tt, yy: valve.rhs(tt, yy, mode),
                (t, t_stop),
                y,
                method=method,
                rtol=rtol,
                atol=atol,
                events=events,
                dense_output=True,
                max_step=1e-2,
            )
            if sol.status < 0:
                raise RuntimeError(sol.message)
            nfev += sol.nfev
            t_reached = float(sol.t[-1])
            while gi < grid.size and grid[gi] <= t_reached:
                pw[gi] = valve.pw(sol.sol(grid[gi])[2], mode[2])
                gi += 1
            if sol.status == 1:
                k = next(i for i, te in enumerate(sol.t_events) if te.size)
                t = float(sol.t_events[k][0])
                y, mode = valve.reset(t, sol.y_events[k][0], mode, guards[k][1])
            else:
                t, y = t_stop, sol.y[:, -1]
    return grid, pw, nfev


def pdl_run(pdl: str, rtol: float, method: str, csv: str | None, extra=()):
    args = [pdl, "valve", *extra, "--rtol", repr(rtol), "--method", method, "--summary", "json", "--dt-out-s", repr(GRID_DT_S)]
    if csv:
        args += ["--out", csv]
    out = subprocess.run(args, check=True, capture_output=True, text=True).stdout
    return json.loads(out)


def pdl_grid_pw(csv: str):
    data = np.genfromtxt(csv, delimiter=",", names=True, dtype=None, encoding=None)
    t, pw = data["t_s"], data["pw_mpa"] * 1e6
    on_grid = np.abs(t / GRID_DT_S - np.round(t / GRID_DT_S)) < 1e-9
    # Event rows can repeat a grid time; keep the first row of each grid time.
    _, first = np.unique(np.round(t[on_grid] / GRID_DT_S).astype(int), return_index=True)
    return pw[on_grid][first]


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--pdl", default=os.path.join("target", "release", "pdl"))
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--json", help="write all measurements here")
    ap.add_argument("--scipy-rtols", default="1e-3,1e-4,1e-5,1e-6,1e-7")
    ap.add_argument("--pdl-rtols", default="1e-3,1e-4,1e-5,1e-6,1e-7,1e-8,1e-9")
    ap.add_argument("--params", help="a pdl parameter file for both models (e.g. docs/valve_flat.toml)")
    ap.add_argument("--cross-check-only", action="store_true", help="only the rtol 1e-10 comparison")
    args = ap.parse_args()
    extra = ["--params", args.params] if args.params else []

    params = tomllib.loads(subprocess.run([args.pdl, "params", *extra], check=True, capture_output=True, text=True).stdout)
    valve = Valve(params)
    tmp = tempfile.mkdtemp(prefix="pdl-peers-")
    ref_csv = os.path.join(tmp, "ref.csv")
    pdl_run(args.pdl, 1e-10, "rodas4", ref_csv, extra)
    ref = pdl_grid_pw(ref_csv)

    def err(pw):
        return float(np.sqrt(np.mean((pw - ref) ** 2)))

    rows = []
    # Independent check of the model: scipy Radau at rtol 1e-10 against pdl at 1e-10.
    _, pw_radau_tight, _ = simulate(valve, "Radau", 1e-10)
    cross = err(pw_radau_tight)
    print(f"cross-check: scipy Radau rtol 1e-10 vs pdl rodas4 rtol 1e-10: RMS pw difference {cross:.3e} Pa")
    if args.cross_check_only:
        return

    for method in ["rodas4", "rosenbrock23", "dp5", "auto"]:
        for rtol in [float(r) for r in args.pdl_rtols.split(",")]:
            csv = os.path.join(tmp, f"{method}-{rtol}.csv")
            s = pdl_run(args.pdl, rtol, method, csv, extra)
            e = err(pdl_grid_pw(csv))
            walls = [pdl_run(args.pdl, rtol, method, None, extra)["wall_s"] for _ in range(max(args.repeats, 5))]
            rows.append(dict(tool="pdl", method=method, rtol=rtol, rms_err_pa=e, time_s=min(walls),
                             time_median_s=float(np.median(walls)), time_max_s=max(walls), steps=s["steps"]))
    for method in ["Radau", "LSODA"]:
        for rtol in [float(r) for r in args.scipy_rtols.split(",")]:
            times = []
            for _ in range(args.repeats):
                t0 = time.perf_counter()
                _, pw, nfev = simulate(valve, method, rtol)
                times.append(time.perf_counter() - t0)
            rows.append(dict(tool="scipy", method=method, rtol=rtol, rms_err_pa=err(pw), time_s=min(times),
                             time_median_s=float(np.median(times)), time_max_s=max(times), steps=None, nfev=nfev))

    print(f"\n{'tool':6} {'method':13} {'rtol':>7} {'rms pw err (Pa)':>16} {'time min (ms)':>14} {'median':>9} {'max':>9}")
    for r in rows:
        print(f"{r['tool']:6} {r['method']:13} {r['rtol']:7.0e} {r['rms_err_pa']:16.3e} {r['time_s']*1e3:14.3f}"
              f" {r['time_median_s']*1e3:9.3f} {r['time_max_s']*1e3:9.3f}")

    print("\nmatched accuracy: the fastest pdl run at least as accurate as each scipy run")
    print(f"{'scipy':13} {'rtol':>7} {'err (Pa)':>10} {'time (ms)':>10} | {'pdl':13} {'rtol':>7} {'err (Pa)':>10}"
          f" {'time (ms)':>10} | {'speed-up':>9}")
    matched = []
    for r in rows:
        if r["tool"] != "scipy":
            continue
        ok = [p for p in rows if p["tool"] == "pdl" and p["rms_err_pa"] <= r["rms_err_pa"]]
        if not ok:
            continue
        best = min(ok, key=lambda p: p["time_s"])
        ratio = r["time_s"] / best["time_s"]
        matched.append(dict(scipy=r, pdl=best, speedup=ratio))
        print(f"{r['method']:13} {r['rtol']:7.0e} {r['rms_err_pa']:10.3e} {r['time_s']*1e3:10.2f} | {best['method']:13}"
              f" {best['rtol']:7.0e} {best['rms_err_pa']:10.3e} {best['time_s']*1e3:10.4f} | {ratio:8.0f}x")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(dict(cross_check_rms_pa=cross, runs=rows, matched=matched), f, indent=2)


if __name__ == "__main__":
    sys.exit(main())
