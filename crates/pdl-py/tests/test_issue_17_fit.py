"""Issue 17, item 3: the dynamic fit from Python (docs/model.md §10.7): `pdl.fit`, and
`pdl.residuals` / `pdl.jacobian` as the parallel map scipy's `least_squares` drives."""

import pickle

import numpy as np
import pytest

import pdl
from pdl_cli import run as cli

NAMES = ["valve.ki", "valve.x0", "valve.damping_length"]


def plant() -> pdl.Params:
    """Issue 17's perturbed valve: K_i −4 %, x_0 +0.05 mm, the damping ×0.7."""
    p = pdl.Params()
    p["valve.ki"] = 0.96 * 13.15
    p["valve.x0"] = 3.15e-3
    p["valve.damping_length"] = 1.4e-3
    return p


def traces(noise_mpa: float = 0.0):
    """The fig7 ramp at 140 mA and fig9's 3 MPa at 190 mA, sampled every 1 ms."""
    out = []
    rng = np.random.default_rng(3)
    for pm, i in ((3.5, 0.14), (3.0, 0.19)):
        p = plant()
        p["inputs.pm_pa.to"] = pm * 1e6
        p["inputs.current_a.value"] = i
        r = pdl.simulate_valve(p, dt_out_s=1e-3)
        a = dict(r.arrays)
        a["pw_mpa"] = a["pw_mpa"] + rng.normal(0.0, noise_mpa, len(a["pw_mpa"])) if noise_mpa else a["pw_mpa"]
        out.append(a)
    return out


def test_residuals_are_a_parallel_map_and_vanish_at_the_plant():
    tr = traces()
    truth = np.array([plant()[n] for n in NAMES])
    nominal = np.array([pdl.Params()[n] for n in NAMES])
    r_truth = pdl.residuals(truth, NAMES, tr)
    assert r_truth.shape == (sum(len(t["t_s"]) for t in tr),)
    # The plant's own traces: what is left is the solver's step pattern on tabulated inputs.
    assert np.sqrt(np.mean(r_truth**2)) < 2e-3
    r_nominal = pdl.residuals(nominal, NAMES, tr)
    assert np.sqrt(np.mean(r_nominal**2)) > 50 * max(np.sqrt(np.mean(r_truth**2)), 1e-6)
    # A (K, D) batch is the rows one by one, bit for bit, whatever the thread count.
    both = pdl.residuals(np.stack([truth, nominal]), NAMES, tr, n_jobs=2)
    assert both.shape == (2, len(r_truth))
    assert np.array_equal(both[0], r_truth) and np.array_equal(both[1], r_nominal)
    assert np.array_equal(pdl.residuals(np.stack([truth, nominal]), NAMES, tr, n_jobs=1), both)
    # Its Jacobian: a weaker magnet (K_i down) limits less Δp, so p_w and the residual rise.
    j = pdl.jacobian(nominal, NAMES, tr)
    assert j.shape == (len(r_truth), 3)
    held = np.concatenate([t["t_s"] > 0.8 for t in tr])
    assert np.all(j[held, 0] < 0), "dp_w/dK_i must be negative where the valve holds"


def test_scipy_least_squares_on_pdl_residuals_recovers_the_valve():
    """scipy drives the residuals, pdl's parallel Jacobian its steps; from a start 2 % off."""
    least_squares = pytest.importorskip("scipy.optimize").least_squares
    tr = traces()
    truth = np.array([plant()[n] for n in NAMES])
    x0 = truth * np.array([1.02, 1.0, 1.1])
    r = least_squares(
        lambda x: pdl.residuals(x, NAMES, tr),
        x0,
        jac=lambda x: pdl.jacobian(x, NAMES, tr),
        x_scale=x0,
        bounds=([10.0, 2.5e-3, 0.5e-3], [16.0, 3.7e-3, 5e-3]),
    )
    assert r.success
    assert np.all(np.abs(r.x / truth - 1.0) < 2e-3), r.x


def test_fit_recovers_the_valve_with_multi_start_and_matches_the_cli(tmp_path):
    tr = traces(noise_mpa=0.005)
    spread = {"valve.ki": "norm:5%", "valve.x0": "unif:0.1mm"}
    f = pdl.fit(tr, NAMES, bounds={"valve.damping_length": (0.5e-3, 5e-3)}, starts=6, tolerances=spread, n_jobs=2)
    assert f.converged, f.termination
    assert len(f.starts) == 6 and all(s["cost"] >= f.starts[f.best]["cost"] for s in f.starts)
    for n in NAMES:
        assert abs(f.estimates[n] - plant()[n]) < 2.0 * f.se[n], (n, f.estimates[n], f.se[n])
    assert abs(f.residual_rms_mpa / 0.005 - 1.0) < 0.05
    assert f.correlation.shape == (3, 3) and np.allclose(np.diag(f.correlation), 1.0)
    assert f.params["valve.ki"] == f.estimates["valve.ki"]
    back = pdl.Params.from_toml_str(f.params_toml)
    assert all(back[n] == f.estimates[n] for n in NAMES)
    assert len(f.traces) == 2 and len(f.traces[0]["fitted_pw_mpa"]) == len(tr[0]["t_s"])
    # The CLI on the same traces gives the same estimate, bit for bit.
    files = []
    for k, t in enumerate(tr):
        path = tmp_path / f"trace{k}.csv"
        rows = np.column_stack([t[c] for c in ("t_s", "pm_mpa", "i_ma", "pw_mpa")])
        np.savetxt(path, rows, delimiter=",", header="t_s,pm_mpa,i_ma,pw_mpa", comments="", fmt="%.17g")
        files.append(str(path))
    out = tmp_path / "fitted.toml"
    args = ["fit", "--traces", ",".join(files), "--fit", ",".join(NAMES), "--bounds", "valve.damping_length=0.5e-3:5e-3"]
    args += ["--starts", "6", "--tol", "valve.ki=norm:5%", "--tol", "valve.x0=unif:0.1mm", "--jobs", "2", "--out", str(out)]
    done = cli(*args)
    assert done.returncode == 0, done.stderr
    from_cli = pdl.Params.from_toml_str(out.read_text())
    assert all(from_cli[n] == f.estimates[n] for n in NAMES)
    # From files, Python reads what the CLI read.
    g = pdl.fit([pdl.read_trace(p) for p in files], NAMES, bounds={"valve.damping_length": (0.5e-3, 5e-3)}, starts=6, tolerances=spread)
    assert g.estimates == f.estimates


def test_every_form_of_a_trace_gives_the_same_residuals(tmp_path):
    """One trace or a list; a mapping, a ValveResult, a CSV path or read_trace's dict: the same
    samples, so the same misfit to the bit (the one-or-many test in `_trace_items`)."""
    p = plant()
    r = pdl.simulate_valve(p, dt_out_s=1e-3)
    a = {k: np.asarray(r.arrays[k]) for k in ("t_s", "pm_mpa", "i_ma", "pw_mpa")}
    path = tmp_path / "trace.csv"
    np.savetxt(path, np.column_stack([a[k] for k in a]), delimiter=",", header="t_s,pm_mpa,i_ma,pw_mpa", comments="", fmt="%.17g")
    nominal = np.array([pdl.Params()[n] for n in NAMES])
    ref = pdl.residuals(nominal, NAMES, [a])
    assert np.sqrt(np.mean(ref**2)) > 1e-3, "the nominal valve must miss the perturbed plant"
    for form in (a, r, [r], str(path), path, [str(path)], pdl.read_trace(path), [pdl.read_trace(path)]):
        assert np.array_equal(pdl.residuals(nominal, NAMES, form), ref), type(form)
    two = pdl.residuals(nominal, NAMES, [a, str(path)])
    assert np.array_equal(two, np.concatenate([ref, ref]))
    with pytest.raises(pdl.ParamError, match=r"traces\[1\]: must be a CSV path"):
        pdl.residuals(nominal, NAMES, [a, 3.0])


def test_bad_fit_input_raises_typed_picklable_errors():
    tr = traces()
    cases = [
        (lambda: pdl.fit(tr, ["valve.kii"]), "no such parameter"),
        (lambda: pdl.fit(tr, ["vehicle.mass"]), "valve run's plant"),
        (lambda: pdl.fit(tr, ["valve.ki"], bounds={"valve.ki": (14.0, 12.0)}), "inverted"),
        (lambda: pdl.fit(tr, ["valve.ki"], bounds={"valve.x0": (1e-3, 2e-3)}), "not a fitted parameter"),
        (lambda: pdl.fit([{"t_s": [0.0, 1.0]}], ["valve.ki"]), "columns t_s, pm_mpa, i_ma, pw_mpa"),
        (lambda: pdl.fit([{k: v[:5] for k, v in tr[0].items()}], ["valve.ki"]), "at least 10"),
        (lambda: pdl.fit(tr, ["valve.ki"], starts=3), "spread or both bounds"),
        (lambda: pdl.fit(tr, ["valve.ki"], loss="l2"), "linear, soft_l1"),
        (lambda: pdl.fit(tr, ["valve.ki"], starts=2.5), "whole number"),
        (lambda: pdl.residuals([1.0, 2.0], ["valve.ki"], tr), "shape"),
        (lambda: pdl.residuals([-1.0], ["valve.ki"], tr), "valve.ki"),
    ]
    for call, match in cases:
        with pytest.raises(pdl.ParamError, match=match) as e:
            call()
        again = pickle.loads(pickle.dumps(e.value))
        assert type(again) is pdl.ParamError and str(again) == str(e.value)
    bad = {k: np.array(tr[0][k], dtype=float) for k in ("t_s", "pm_mpa", "i_ma", "pw_mpa")}
    bad["pw_mpa"][4] = np.nan
    with pytest.raises(pdl.ParamError, match="row 4: pw_mpa is NaN"):
        pdl.fit([bad], ["valve.ki"])


def test_a_fit_that_runs_out_of_evaluations_still_reports_its_best_estimate():
    f = pdl.fit(traces(), ["valve.ki", "valve.x0"], max_evaluations=3)
    assert not f.converged and "budget" in f.termination
    nominal = pdl.Params()
    assert f.estimates["valve.ki"] != nominal["valve.ki"] and np.isfinite(f.se["valve.ki"])
