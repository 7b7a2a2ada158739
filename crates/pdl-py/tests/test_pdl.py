"""The Python API against the engine and the CLI: results, parameters, and bad input."""

import json
import math
import os
import subprocess

import numpy as np
import pytest

import pdl


def cli(*args):
    """Run the `pdl` binary the test command built (PDL_CLI), or skip if none is given."""
    exe = os.environ.get("PDL_CLI")
    if not exe:
        pytest.skip("PDL_CLI not set (scripts/test-all sets it)")
    out = subprocess.run([exe, *args], capture_output=True, text=True, check=True)
    return json.loads(out.stdout)


def test_default_valve_run_limits_dp_by_the_static_law():
    r = pdl.simulate_valve()
    s = r.summary
    assert abs(s["dp_final_mpa"] - s["dp_lim_static_mpa"]) < 0.03
    assert abs(s["dp_lim_static_mpa"] - 1.166) < 1e-3
    assert s["openings"] == 2 and isinstance(s["openings"], int)
    # Arrays: named with units, on the grid plus one row per event, x within its stops.
    assert r.t.shape == r.x_mm.shape == r.pw_mpa.shape
    assert np.all(np.diff(r.t) >= 0)
    assert r.x_mm.min() > -1e-9 and r.x_mm.max() < 0.3 + 1e-9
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
    pdl_run = pdl.simulate_hil("mild", "pdl").summary
    pwm_run = pdl.simulate_hil("mild", "pwm").summary
    assert pdl_run["stopped"] is True
    assert pdl_run["rmse_mpa"] < 0.3 * pwm_run["rmse_mpa"]
    assert math.isclose(pdl_run["mean_decel_mps2"], 2.33, rel_tol=0.1)
