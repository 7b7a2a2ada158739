"""One vocabulary (issue 15): Python's results and the CLI's JSON carry the same keys, in the
same order, with the same values, for every run kind and scenario; the names come from the
core's tables, which `pdl.keys` shows."""

import math
from pathlib import Path

import numpy as np
import pytest

import pdl
import pdl_cli

ROOT = Path(__file__).resolve().parents[3]
PEDAL = str(ROOT / "docs" / "pedal_example.csv")


cli_json = pdl_cli.json_out


def assert_same_summary(python, cli):
    """Keys in the same order; values equal to the bit (JSON keeps a float's shortest
    round-trip text), `None` where JSON has `null`; only the wall time may differ."""
    assert list(python) == list(cli)
    for key, value in cli.items():
        if key == "wall_s":
            assert isinstance(python[key], float) and python[key] > 0
            continue
        assert python[key] == value, (key, python[key], value)
        assert type(python[key]) is type(value), (key, type(python[key]), type(value))


@pytest.mark.parametrize(
    "sets",
    [
        [],
        ["inputs.current_a.value=0.17", "inputs.pm_pa.to=3e6"],
        ["inputs.pm_pa.to=1.5MPa"],
    ],
)
def test_valve_summary_is_the_clis(sets):
    args = [a for s in sets for a in ("--set", s)]
    cli = cli_json("valve", *args, "--summary", "json")
    p = pdl.Params()
    for s in sets:
        path, value = s.split("=")
        p[path] = float(value.replace("MPa", "e6"))
    assert_same_summary(pdl.simulate_valve(p).summary, cli)


@pytest.mark.parametrize("scenario", ["mild", "medium", "dynamic", PEDAL])
@pytest.mark.parametrize("controller", ["pdl", "pwm"])
def test_braking_summary_is_the_clis(scenario, controller):
    cli = cli_json("braking", "--scenario", scenario, "--controller", controller, "--summary", "json")
    r = pdl.simulate_braking(scenario, controller)
    assert_same_summary(r.summary, cli)
    assert r.summary["scenario"] == scenario and r.summary["controller"] == controller
    # The old name is the same function.
    assert pdl.simulate_hil is pdl.simulate_braking


def test_stats_are_the_summarys_solver_keys():
    r = pdl.simulate_valve()
    assert r.stats["steps"] == r.summary["steps"] > 0
    assert "accepted" not in r.stats
    assert set(r.stats) == {"method", "rtol", "steps", "rejected", "rhs_evals", "jac_evals",
                            "lu_decomps", "method_switches", "events", "wall_s"}
    assert isinstance(r.summary["openings"], int)
    assert r.summary["final_mode"] in ("seated", "free", "full_open")
    b = pdl.simulate_braking("mild")
    assert isinstance(b.summary["stopped"], bool) and b.summary["stopped"]


def test_keys_name_units_and_meanings_of_every_key_and_column():
    for kind, result in [("valve", pdl.simulate_valve()), ("braking", pdl.simulate_braking("mild"))]:
        vocab = pdl.keys(kind)
        names = [k for k, _, _ in vocab]
        # Every key of the summary is explained (the label key comes first and is the case).
        labels = [k for k in result.summary if k not in names]
        assert labels == ([] if kind == "valve" else ["scenario"])
        assert all(unit and meaning for _, unit, meaning in vocab)
        columns = [c for c, _, _ in pdl.keys(f"{kind}_columns")]
        assert columns == list(result.arrays)
    with pytest.raises(pdl.ParamError, match="valve, braking"):
        pdl.keys("tyre")


def test_a_sweep_takes_a_pedal_file_as_the_cli_does():
    table = pdl.sweep({"vehicle.mass": [1200.0, 1300.0]}, scenario=PEDAL, metrics=["rmse_mpa", "stopped"])
    cols = table if isinstance(table, dict) else {k: table[k].to_numpy() for k in table.columns}
    assert list(cols["status"]) == ["ok", "ok"]
    assert np.all(np.asarray(cols["stopped"]) == 1.0)
    # The same run as a single braking run of the same file.
    p = pdl.Params()
    p["vehicle.mass"] = 1300.0
    assert float(np.asarray(cols["rmse_mpa"])[1]) == pdl.simulate_braking(PEDAL, params=p).summary["rmse_mpa"]
    with pytest.raises(pdl.ParamError, match="no such pedal file"):
        pdl.sweep("vehicle.mass", scenario="no_such_pedal.csv")


def test_a_missing_value_is_none_in_both():
    # One opening at 1.5 MPa: no modulation period, null in JSON and None here.
    p = pdl.Params()
    p["inputs.pm_pa.to"] = 1.5e6
    s = pdl.simulate_valve(p).summary
    assert s["openings"] == 1
    assert s["modulation_period_s"] is None
    assert not math.isnan(s["dp_final_mpa"])


def test_every_parameter_is_described():
    for path, unit in pdl.Params.paths():
        assert len(pdl.Params.doc(path)) > 10, path
    assert "Default 340" in pdl.Params.doc("ks")
    assert "Magnet force law" in pdl.Params.doc("valve.magnet")
    with pytest.raises(pdl.ParamError, match="no such parameter"):
        pdl.Params.doc("kss")


def test_pdl_params_explains_every_field_and_reads_back(tmp_path):
    text = pdl_cli.run("params", "--set", "ks=320").stdout
    lines = text.splitlines()
    for k, line in enumerate(lines):
        if " = " in line and not line.startswith("#"):
            assert lines[k - 1].startswith("# "), line
    path = tmp_path / "p.toml"
    path.write_text(text)
    assert pdl.Params.from_toml(str(path))["ks"] == 320.0


def test_pictures_are_titled_with_units():
    mpl = pytest.importorskip("matplotlib")
    mpl.use("Agg")
    fig = pdl.simulate_valve().plot()
    titles = [ax.get_title() for ax in fig.axes]
    assert titles == ["Pressures", "Core position (0 on the seat)"]
    assert fig.axes[1].get_ylabel() == "x (mm)" and "140 mA" in fig._suptitle.get_text()
    fig = pdl.simulate_braking("mild").plot()
    shown = [ax for ax in fig.axes if ax.get_visible()]
    assert len(shown) == 6 and all(ax.get_title() for ax in shown)
    # A legend only where a panel has more than one curve (the current beside its command).
    assert [ax.get_legend() is not None for ax in shown] == [False, True, True, False, True, False]
    assert shown[-1].get_ylabel() == "temperature (°C)"
    sweep = pdl.sweep({"ks": [320.0, 340.0, 360.0]}, scenario="fig7")
    fig = pdl.plot_study(sweep)
    assert "dp_final_mpa" in [ax.get_title() for ax in fig.axes]
    mc = pdl.monte_carlo({"ks": "norm:5%"}, samples=200, scenario="fig7")
    fig = pdl.plot_study(mc, spec=("dp_final_mpa", 1.05, 1.3))
    assert "yield dp_final_mpa" in fig._suptitle.get_text()


def test_plot_study_refuses_what_is_not_a_study_table():
    with pytest.raises(pdl.ParamError, match="run and status"):
        pdl.plot_study({"x": [1.0]})
    with pytest.raises(pdl.ParamError, match="run and status"):
        pdl.plot_study([1, 2, 3])
    table = pdl.sweep({"ks": [320.0, 340.0]}, scenario="fig7")
    with pytest.raises(pdl.ParamError, match="kpi, low, high"):
        pdl.plot_study(table, spec=("dp_final_mpa", 1.0))
