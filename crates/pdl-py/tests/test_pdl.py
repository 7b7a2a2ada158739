"""The Python API against the engine and the CLI: results, parameters, and bad input."""

import math
import pathlib
import os

import numpy as np
import pytest

import pdl
import pdl_cli


cli = pdl_cli.json_out


def test_default_valve_run_limits_dp_by_the_static_law():
    r = pdl.simulate_valve()
    s = r.summary
    assert abs(s["dp_final_mpa"] - s["dp_lim_static_mpa"]) < 0.03
    assert abs(s["dp_lim_static_mpa"] - 1.166) < 1e-3
    # The default valve opens and closes while the inlet ramps (20 times at 3.5 MPa).
    assert s["openings"] > 10 and isinstance(s["openings"], int)
    # Arrays: named with units, on the grid plus one row per event, x within its stops.
    assert r.t.shape == r.x_mm.shape == r.pw_mpa.shape
    assert np.all(np.diff(r.t) >= 0)
    # Within the stroke to what the solver resolves of it (atol 1e-6 of the 0.3 mm stroke): the
    # grid rows are the dense output, which may dip that far below the seat before an impact.
    assert r.x_mm.min() > -3e-7 and r.x_mm.max() < 0.3 + 3e-7
    assert np.allclose(r.dp_mpa, r.pm_mpa - r.pw_mpa)
    assert len(r.events) == sum(r.stats["events"].values())
    assert "seat_impact" in r.t_events


def test_python_equals_the_cli_bit_for_bit():
    for pm, i in [(3.5, 140), (2.5, 170)]:
        c = cli("valve", "--pm-mpa", str(pm), "--current-ma", str(i), "--summary", "json")
        p = pdl.Params()
        p.update({"inputs.pm_pa.to": pm * 1e6, "inputs.current_a.value": i * 1e-3})
        s = pdl.simulate_valve(p).summary
        for key in ("dp_final_mpa", "pw_final_mpa", "settle_time_s", "steps"):
            assert s[key] == c[key], key
    c = cli("hil", "--scenario", "mild", "--summary", "json")
    s = pdl.simulate_hil("mild", "pdl").summary
    for key in ("rmse_mpa", "mean_decel_mps2", "stop_distance_m", "energy_recovered_wh", "steps"):
        assert s[key] == c[key], key


def test_params_by_path_suffix_and_attribute():
    p = pdl.Params()
    assert p["valve.ks"] == p["ks"] == p.valve.ks == 340.0
    p.valve.ks = 300
    assert p["valve.ks"] == 300.0
    p["caliper.xwm"] = 2e-4
    assert p.caliper.xwm == 2e-4
    assert p.inputs.pm_pa.to == 3.5e6
    assert pdl.Params.resolve("mass") == "vehicle.mass"
    q = p.copy()
    q.valve.ks = 310
    assert p.valve.ks == 300 and q != p
    assert pdl.Params.from_toml_str(p.to_toml()) == p
    assert ("valve.ks", "N/m") in pdl.Params.paths()


def test_toml_files_round_trip(tmp_path):
    f = tmp_path / "p.toml"
    f.write_text("[valve]\nks = 320.0\n")
    p = pdl.Params.from_toml(str(f))
    assert p.valve.ks == 320.0 and p.valve.ki == 13.15
    out = tmp_path / "all.toml"
    p.to_toml(str(out))
    assert pdl.Params.from_toml(str(out)) == p


@pytest.mark.parametrize(
    "path, value, needle",
    [
        ("valve.kss", 1.0, "closest: valve.ks"),
        ("cd", 0.6, "ambiguous"),
        ("valve.ks", -1.0, "must be > 0"),
        ("valve.ks", float("nan"), "valve.ks"),
        ("valve.ks", float("inf"), "valve.ks"),
        ("valve.ks", "stiff", "must be a number"),
        ("valve.ks", None, "must be a number"),
        ("valve.ks", True, "not a bool"),
        ("valve.xm", 1e3, "valve.xm"),
        ("valve.stiction_n", -1e-3, "valve.stiction_n"),
        ("ecu.ki", -1.0, "ecu.ki"),
        ("valve.friction_n", 0.01, "valve.stiction_n .* at least valve.friction_n"),
    ],
)
def test_bad_parameters_raise_param_error_and_change_nothing(path, value, needle):
    p = pdl.Params()
    before = p.to_toml()
    with pytest.raises(pdl.ParamError, match=needle):
        p[path] = value
    assert p.to_toml() == before
    assert issubclass(pdl.ParamError, pdl.PdlError)


def test_other_bad_input_is_typed_too(tmp_path):
    with pytest.raises(pdl.ParamError):
        pdl.Params({"valve.ks": 300, "valve.nope": 1})
    with pytest.raises(pdl.ParamError, match="no such parameter"):
        pdl.Params()["nope"]
    with pytest.raises(pdl.ParamError):
        pdl.Params()[3]
    with pytest.raises(AttributeError):
        pdl.Params().nosection
    with pytest.raises(pdl.ParamError, match="must be > 0 s"):
        pdl.simulate_valve(dt_out_s=0)
    with pytest.raises(pdl.ParamError, match="must be one of mild"):
        pdl.simulate_hil("wet")
    with pytest.raises(pdl.ParamError, match="pdl or pwm"):
        pdl.simulate_hil("mild", "bang-bang")
    with pytest.raises(pdl.ParamError, match="pdl.Params"):
        pdl.simulate_valve({"valve.ks": 1})
    bad = tmp_path / "bad.toml"
    bad.write_text("[valve]\nks = \n")
    with pytest.raises(pdl.ParamError, match="bad.toml"):
        pdl.Params.from_toml(str(bad))
    with pytest.raises(pdl.ParamError, match="No such file"):
        pdl.Params.from_toml(str(tmp_path / "missing.toml"))


def test_solver_failures_raise_solver_error_with_kind_and_time():
    p = pdl.Params()
    p["solver.max_steps"] = 50
    with pytest.raises(pdl.SolverError) as e:
        pdl.simulate_valve(p)
    assert e.value.kind == "max_steps_exceeded"
    assert 0 < e.value.t_s < 1.5


def test_hil_run_summary_matches_table3_in_kind():
    pdl_run = pdl.simulate_hil("medium", "pdl").summary
    pwm_run = pdl.simulate_hil("medium", "pwm").summary
    assert pdl_run["stopped"] is True
    # 75 % of PWM's error in medium (docs/model.md §10.3; PWM wins mild).
    assert pdl_run["rmse_mpa"] < 0.8 * pwm_run["rmse_mpa"]
    assert math.isclose(pdl_run["mean_decel_mps2"], 3.49, rel_tol=0.1)
    # The coil warms a little, nothing leaves the model's range.
    assert 20.0 < pdl_run["coil_temp_max_c"] < 21.0 and pdl_run["warnings"] == ""


cli_text = pdl_cli.run


def test_sweep_equals_the_cli_sweep():
    t = pdl.sweep("ks", n_jobs=2)
    assert len(t["run"]) == 11
    c = cli("sweep", "--param", "ks", "--summary", "json")
    for k, row in enumerate(c["rows"]):
        assert t["valve.ks"][k] == row["valve.ks"]
        assert t["dp_final_mpa"][k] == row["dp_final_mpa"]
    # Raising k_s lowers the limited Δp.
    assert np.all(np.diff(t["dp_final_mpa"]) < 0)


def test_monte_carlo_equals_the_cli_bit_for_bit_and_ignores_n_jobs(tmp_path):
    tol = {"valve.ks": "norm:10%", "valve.x0": "unif:±0.05mm"}
    a = pdl.monte_carlo(tol, samples=200, seed=9, sampling="lhs", n_jobs=1)
    b = pdl.monte_carlo(tol, samples=200, seed=9, sampling="lhs", n_jobs=2)
    for k in a:
        assert list(a[k]) == list(b[k]), k
    out = tmp_path / "mc.csv"
    r = cli_text("mc", "--samples", "200", "--seed", "9", "--sampling", "lhs", "--tol", "valve.ks=norm:10%",
                 "--tol", "valve.x0=unif:±0.05mm", "--out", str(out), "--progress", "off")
    assert r.returncode == 0, r.stderr
    lines = out.read_text().splitlines()
    header = lines[0].split(",")
    rows = [dict(zip(header, line.split(","))) for line in lines[1:]]
    assert len(rows) == 200
    for k, row in enumerate(rows):
        assert int(row["stream"]) == a["stream"][k]
        for col in ("valve.ks", "valve.x0", "dp_final_mpa", "settle_time_s"):
            assert float(row[col]) == a[col][k], (k, col)


def test_evaluate_is_vectorised_and_checks_its_input():
    x = np.column_stack([np.linspace(300, 380, 64), np.full(64, 13.15)])
    y = pdl.evaluate(x, ["ks", "ki"])
    y2 = pdl.evaluate(x, ["ks", "ki"], metric=["dp_final_mpa", "dp_lim_static_mpa"])
    assert y.shape == (64,) and y2.shape == (64, 2) and np.array_equal(y2[:, 0], y)
    # A stiffer spring, a lower limit: the law falls strictly; each run ends on it within 5 %
    # (where the modulating core last seats moves a little from run to run).
    assert np.all(np.diff(y2[:, 1]) < 0)
    assert np.all(np.abs(y / y2[:, 1] - 1) < 0.05)
    # The same point as a single run gives the same value.
    p = pdl.Params({"valve.ks": x[5, 0]})
    assert pdl.simulate_valve(p).summary["dp_final_mpa"] == y[5]
    for bad, needle in [
        (np.ones(3), "2-D"),
        (np.ones((3, 3)), "3 columns but 2 names"),
        ([["a", "b"]], "array of numbers"),
        (np.array([[np.nan, 13.0]]), "must be finite"),
    ]:
        with pytest.raises(pdl.ParamError, match=needle):
            pdl.evaluate(bad, ["ks", "ki"])
    with pytest.raises(pdl.ParamError, match="no such parameter"):
        pdl.evaluate(x, ["kss", "ki"])
    with pytest.raises(pdl.ParamError, match="n_jobs = 0"):
        pdl.evaluate(x, ["ks", "ki"], n_jobs=0)
    # A non-physical row: raise by default, NaN on request.
    xm = np.array([[0.3e-3], [-0.1e-3]])
    with pytest.raises(pdl.SolverError, match="row 1"):
        pdl.evaluate(xm, ["xm"])
    assert np.isnan(pdl.evaluate(xm, ["xm"], on_error="nan")[1])


def test_failed_runs_of_a_study_are_rows_not_exceptions():
    t = pdl.monte_carlo(["valve.xm=norm:±0.5mm"], samples=300, seed=3)
    bad = [i for i, s in enumerate(t["status"]) if s != "ok"]
    assert bad and all(t["status"][i] == "invalid_parameters" for i in bad)
    assert all(np.isnan(t["dp_final_mpa"][i]) and "valve.xm" in t["error"][i] for i in bad)
    for args, needle in [
        ({"tolerances": {"valve.ks": "gauss:5%"}}, "unknown distribution"),
        ({"tolerances": {"valve.ks": "norm:5%"}, "samples": 0}, "samples"),
        ({"tolerances": {"valve.ks": "norm:5%"}, "sampling": "halton"}, "random, lhs, sobol"),
        ({"tolerances": {"valve.ks": "norm:5%"}, "scenario": "fig8"}, "must be one of valve"),
        ({"tolerances": {"valve.ks": "norm:5%"}, "metrics": ["rmse_mpa"]}, "valve runs report"),
    ]:
        with pytest.raises(pdl.ParamError, match=needle):
            pdl.monte_carlo(**args)


def test_ctrl_c_interrupts_a_long_study_promptly(sigint_raises):
    import signal
    import threading
    import time

    # 200 000 runs take 10-30 s on two cores: a missed interrupt fails in seconds, not minutes
    # (the first version ran 10^7 and, with SIGINT ignored by the caller, took 23 minutes).
    timer = threading.Timer(0.3, lambda: os.kill(os.getpid(), signal.SIGINT))
    t0 = time.monotonic()
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            pdl.monte_carlo({"valve.ks": "norm:10%"}, samples=200_000, n_jobs=2)
    finally:
        timer.cancel()
    assert time.monotonic() - t0 < 5.0


def test_salib_sobol_indices_match_the_linearised_static_law():
    pytest.importorskip("SALib")
    import importlib.util
    import pathlib

    path = pathlib.Path(__file__).parent.parent / "examples" / "sobol_valve.py"
    spec = importlib.util.spec_from_file_location("sobol_valve", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    s = mod.sobol_indices(512)
    lin = mod.linearised_shares()
    # Nearly additive: first-order and total indices both match the variance shares.
    for k in range(4):
        assert abs(s["S1"][k] - lin[k]) < 0.08, (k, s["S1"][k], lin[k])
        assert abs(s["ST"][k] - lin[k]) < 0.05, (k, s["ST"][k], lin[k])
    assert sum(s["S1"]) == pytest.approx(1.0, abs=0.1)


def test_dask_local_cluster_gives_the_local_result():
    distributed = pytest.importorskip("distributed")
    import pdl.dask

    tol = {"valve.ks": "norm:10%", "valve.ki": "norm:5%"}
    local = pdl.monte_carlo(tol, samples=500, seed=4, sampling="lhs")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        with distributed.Client(cluster) as client:
            remote = pdl.dask.monte_carlo(client, tol, samples=500, seed=4, sampling="lhs", chunk=128, n_jobs=1)
            grid = pdl.dask.sweep(client, {"ks": [300.0, 340.0, 380.0]}, chunk=2, n_jobs=1)
            with pytest.raises(pdl.ParamError, match="unknown distribution"):
                pdl.dask.monte_carlo(client, {"valve.ks": "gauss:5%"}, samples=10)
    for k in local:
        assert list(local[k]) == list(remote[k]), k
    assert list(grid["dp_final_mpa"]) == list(pdl.sweep({"ks": [300.0, 340.0, 380.0]})["dp_final_mpa"])


def test_hil_trace_arrays_equal_the_cli_trace(tmp_path):
    r = pdl.simulate_hil("mild", "pdl")
    assert r.t.shape == r.pw_mpa.shape == r.p_equiv_mpa.shape
    assert np.all(np.diff(r.t) > 0)
    # Eq 32 from the arrays, over the braking event, is the summary's RMSE.
    event = r.t >= 1.0
    rmse = np.sqrt(np.mean((r.p_equiv_mpa[event] - r.pm_mpa[event]) ** 2))
    assert rmse == pytest.approx(r.summary["rmse_mpa"], rel=1e-3)
    out = tmp_path / "hil.csv"
    c = cli_text("hil", "--scenario", "mild", "--out", str(out))
    assert c.returncode == 0, c.stderr
    lines = out.read_text().splitlines()
    header = lines[0].split(",")
    assert header == list(r.arrays)
    last = [float(v) for v in lines[-1].split(",")]
    assert last == [float(r.arrays[k][-1]) for k in header]
    assert len(lines) - 1 == len(r.t)


def test_dry_friction_moves_the_lift_off_and_reports_stick_slip():
    """docs/model.md §2.4: with F_c = F_st = 10 mN the slow static curve ends 17 kPa lower."""
    flat = pathlib.Path(__file__).resolve().parents[3] / "docs" / "valve_flat.toml"

    def run(f):
        p = pdl.Params.from_toml(str(flat))
        p.update({"valve.stiction_n": f, "valve.friction_n": f})
        p["inputs.pm_pa.t_end_s"] = 3.1
        p["inputs.t_end_s"] = 3.5
        return pdl.simulate_valve(p)

    dry, smooth = run(0.01), run(0.0)
    shift_kpa = (dry.summary["dp_final_mpa"] - smooth.summary["dp_final_mpa"]) * 1e3
    assert -17.6 < shift_kpa < -16.4, shift_kpa
    assert dry.summary["events"]["core_sticks"] >= 3
    assert smooth.summary["events"]["core_sticks"] == 0
    assert "f_friction_n" in dry.arrays
    assert max(abs(f) for f in smooth.arrays["f_friction_n"]) == 0.0


def test_the_ecu_calibration_is_its_own_path_and_short_names_mean_the_plant():
    """docs/model.md §10.4: `ki` is the plant's K_i, `ecu.ki` the ECU's belief of it."""
    p = pdl.Params()
    assert p["ecu.ki"] == p["valve.ki"] == 13.15
    p["ki"] = 12.0
    assert (p["valve.ki"], p["ecu.ki"]) == (12.0, 13.15)
    with pytest.raises(pdl.ParamError, match="ecu.coil_r_ohm"):
        p["ecu.coil_r_ohm"] = 0.0


def test_fit_static_recovers_the_law_and_its_calibration_reads_back():
    """docs/model.md §10.5: ten noisy points of a valve 4 % weak in K_i."""
    p = pdl.Params()
    ki, x0 = 0.96 * 13.15, 3.15e-3
    a_s = 5.8753e-7  # about the default valve's A_s; the fit uses the ECU's exact one
    i_ma = [120.0 + 10.0 * k for k in range(10)]
    rng = np.random.default_rng(7)
    dp = [(ki * i * 1e-3 - 340.0 * (x0 + 0.3e-3)) / a_s * 1e-6 + rng.normal(0.0, 0.005) for i in i_ma]
    f = pdl.fit_static(i_ma, dp, params=p)
    assert abs(f["ki_n_per_a"] / ki - 1.0) < 0.01
    assert abs(f["ki_n_per_a"] - ki) < 3.0 * f["ki_se_n_per_a"] + 1e-3
    assert f["r2"] > 0.999 and f["hysteresis_mpa"] is None and len(f["residuals_mpa"]) == 10
    back = pdl.Params.from_toml_str(f["ecu_toml"])
    assert back["ecu.ki"] == f["ki_n_per_a"] and back["ecu.x0"] == f["x0_m"]
    with pytest.raises(pdl.ParamError, match="at least 3 points"):
        pdl.fit_static([130, 190], [0.9, 2.3])
    with pytest.raises(pdl.ParamError, match="as many points"):
        pdl.fit_static([130, 160, 190], [0.9, 2.3])
    with pytest.raises(pdl.ParamError, match="point 1"):
        pdl.fit_static([130, float("nan"), 190], [0.9, 1.6, 2.3])


def test_compare_over_tolerances_is_the_cli_s_bit_for_bit_and_calibration_brings_pdl_back():
    """docs/model.md §10.6: three units of a ±5 % K_i spread, PWM and PDL, the ECU nominal and
    end-of-line calibrated; the rows are `pdl compare --tol ... --json`'s."""
    c = pdl.compare({"valve.ki": "norm:5%"}, samples=3, seed=1, n_jobs=2)
    rows = c.rows  # also c.table: a DataFrame with pandas, these dicts without
    assert len(c.table) == 12
    assert len(rows) == 12 and all(r["units"] == 3 for r in rows)
    by = {(r["scenario"], r["controller"], r["ecu"]): r for r in rows}
    mild_nominal, mild_eol = by["mild", "pdl", "nominal"], by["mild", "pdl", "end-of-line"]
    # Uncalibrated, a unit a percent off is far worse than the nominal one; calibrated, it is not.
    assert mild_nominal["rmse_mpa_p50"] > 3 * mild_nominal["rmse_mpa_nominal"]
    assert mild_eol["rmse_mpa_p95"] < 1.5 * mild_nominal["rmse_mpa_nominal"]
    assert mild_nominal["paper_rmse_mpa"] == 3.105e-3 and mild_eol["paper_rmse_mpa"] is None
    units = c.units
    assert list(units["valve.ki"]) != [13.15] * 3 and len(units["mild_pdl_eol_rmse_mpa"]) == 3
    v = cli("compare", "--tol", "valve.ki=norm:5%", "--samples", "3", "--seed", "1", "--progress", "off", "--json")
    for r in v["robustness"]:
        mine = by[r["scenario"], r["controller"], r["ecu"]]
        assert r["units"] == mine["units"]
        for kpi in ("rmse_mpa", "mean_decel_mps2"):
            for q in ("nominal", "p5", "p50", "p95"):
                assert r[kpi][q] == mine[f"{kpi}_{q}"], (r, kpi, q)
    # Without tolerances: the nominal unit only (Table 3).
    t3 = pdl.compare()
    assert t3.units is None
    assert {r["units"] for r in t3.rows} == {0}
    assert t3.rows[2]["rmse_mpa_nominal"] == mild_nominal["rmse_mpa_nominal"]
    with pytest.raises(pdl.ParamError, match="valve.kj"):
        pdl.compare({"valve.kj": "norm:5%"}, samples=2)


def test_simd_reports_what_the_cli_reports():
    """`pdl.simd()` is the `simd:` line of `pdl --version`, as a dict: one report, two surfaces."""
    s = pdl.simd()
    assert set(s) == {"isa", "lanes", "detected_isa", "avx512_built", "description"}
    assert s["isa"] in ("avx512", "avx2", "sse2", "baseline")
    assert s["lanes"] == 4
    assert f"side by side on {s['isa']}" in s["description"]
    out = pdl_cli.run("--version")
    assert out.returncode == 0, out.stderr
    assert out.stdout.splitlines() == [f"pdl {pdl.__version__}", f"simd: {s['description']}"]
