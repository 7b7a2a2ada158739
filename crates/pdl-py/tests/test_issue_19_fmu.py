"""Issue 19: the valve FMU `pdl fmu` writes (FMI 2.0 Co-Simulation), checked by FMPy: its
validator, its slave driven at 1 ms against `pdl valve`, start values, FMU state, bad calls."""

import csv
import math
import pathlib
import shutil
from typing import Any, Dict, List, Tuple

import pytest

import pdl_cli

fmpy = pytest.importorskip("fmpy")
from fmpy import extract, read_model_description  # noqa: E402
from fmpy.fmi2 import FMU2Slave  # noqa: E402
from fmpy.validation import validate_fmu  # noqa: E402

TIGHT = {"solver.rtol": 1e-10, "solver.atol": 1e-12}


@pytest.fixture(scope="module")
def fmu(tmp_path_factory: pytest.TempPathFactory) -> pathlib.Path:
    path = tmp_path_factory.mktemp("fmu") / "valve.fmu"
    out = pdl_cli.run("fmu", "--model", "valve", "--out", str(path))
    assert out.returncode == 0, out.stderr
    return path


class Slave:
    """FMPy's FMU2Slave or FMU3Slave on a valve FMU, with its variables by name; an FMI 3.0
    instance logs into `logged`."""

    def __init__(self, fmu: pathlib.Path, parameters: Dict[str, float], **instantiate: Any) -> None:
        self.md = read_model_description(str(fmu))
        self.v3 = self.md.fmiVersion.startswith("3")
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.dir = extract(str(fmu))
        self.logged: List[str] = []
        ident = self.md.coSimulation.modelIdentifier
        if self.v3:
            from fmpy.fmi3 import FMU3Slave

            def log(env: Any, status: int, category: Any, message: bytes) -> None:
                self.logged.append(message.decode())

            self.s = FMU3Slave(guid=self.md.instantiationToken, unzipDirectory=self.dir,
                               modelIdentifier=ident, instanceName="valve3")
            self.s.instantiate(logMessage=log, **instantiate)
            self.s.enterInitializationMode(startTime=0.0)
        else:
            self.s = FMU2Slave(guid=self.md.guid, unzipDirectory=self.dir, modelIdentifier=ident,
                               instanceName="valve")
            self.s.instantiate(**instantiate)
            self.s.setupExperiment(startTime=0.0)
            self.s.enterInitializationMode()
        for k, v in parameters.items():
            self.set({k: v})

    def get(self, *names: str) -> List[float]:
        vrs = [self.vr[n] for n in names]
        return list(self.s.getFloat64(vrs) if self.v3 else self.s.getReal(vrs))

    def set(self, values: Dict[str, float]) -> None:
        (self.s.setFloat64 if self.v3 else self.s.setReal)([self.vr[n] for n in values], list(values.values()))

    def close(self) -> None:
        self.s.terminate()
        self.s.freeInstance()
        shutil.rmtree(self.dir, ignore_errors=True)


def ramp(t: float, t0: float, t1: float, top: float) -> Tuple[float, float]:
    """A ramp's value and right slope at t."""
    if t < t0 - 1e-12:
        return 0.0, 0.0
    if t < t1 - 1e-12:
        return top * (t - t0) / (t1 - t0), top / (t1 - t0)
    return top, 0.0


def drive(fmu: pathlib.Path, top_pa: float, current_a: float, parameters: Dict[str, float],
          h: float = 1e-3, t_end: float = 1.5) -> List[Tuple[float, float]]:
    """`(t, pw_pa)` at every communication point, the paper's ramp 0.1-0.6 s set with its slope:
    FMI 2.0's input derivative, or the rate input FMI 3.0 has in its place."""
    sl = Slave(fmu, parameters)
    sl.set({"current_a": current_a})
    sl.s.exitInitializationMode()
    out = []
    n = round(t_end / h)
    for k in range(n + 1):
        t = k * h
        out.append((t, sl.get("pw_pa")[0]))
        if k == n:
            break
        v, d = ramp(t, 0.1, 0.6, top_pa)
        if sl.v3:
            sl.set({"pm_pa": v, "pm_rate_pa_s": d})
            _, terminate, early, last = sl.s.doStep(currentCommunicationPoint=t, communicationStepSize=h)
            assert not terminate and not early and abs(last - (t + h)) < 1e-12
        else:
            sl.set({"pm_pa": v})
            sl.s.setRealInputDerivatives([sl.vr["pm_pa"]], [1], [d])
            sl.s.doStep(currentCommunicationPoint=t, communicationStepSize=h)
    if sl.v3:
        assert sl.get("time")[0] == pytest.approx(t_end, abs=1e-12)
    sl.close()
    return out


def reference(tmp: pathlib.Path, *sets: str) -> Dict[int, float]:
    """`pdl valve`'s p_w (Pa) at its 1 ms grid rows, by step index."""
    path = tmp / "ref.csv"
    out = pdl_cli.run("valve", "--out", str(path), "--dt-out-s", "1e-3", *sets)
    assert out.returncode == 0, out.stderr
    ref: Dict[int, float] = {}
    with open(path) as f:
        for row in csv.DictReader(f):
            t = float(row["t_s"])
            k = round(t / 1e-3)
            if abs(k * 1e-3 - t) < 1e-12 and k not in ref:
                ref[k] = float(row["pw_mpa"]) * 1e6
    return ref


def worst_mpa(run: List[Tuple[float, float]], ref: Dict[int, float]) -> float:
    return max(abs(pw - ref[round(t / 1e-3)]) for t, pw in run) * 1e-6


def sets_of(parameters: Dict[str, float]) -> List[str]:
    return [a for k, v in parameters.items() for a in ("--set", f"{k}={v}")]


def test_the_fmu_passes_fmpys_validator(fmu: pathlib.Path) -> None:
    problems = validate_fmu(str(fmu))
    print("validate_fmu:", problems)
    assert problems == []
    md = read_model_description(str(fmu))
    names = {v.name for v in md.modelVariables}
    assert {"pm_pa", "current_a", "pw_pa", "dp_pa", "x_m", "v_m_s", "q_m3_s", "mode"} <= names
    assert {"valve.ks", "valve.ki", "fluid.rho", "caliper.aw"} <= names
    assert md.coSimulation.canInterpolateInputs and md.coSimulation.canGetAndSetFMUstate


@pytest.mark.parametrize("case,top,current", [("fig7", 3.5e6, 0.14), ("fig9", 3.0e6, 0.19)])
def test_fmpy_at_1_ms_follows_pdl_valve(fmu: pathlib.Path, tmp_path: pathlib.Path, case: str,
                                        top: float, current: float) -> None:
    base = ["--pm-mpa", str(top * 1e-6), "--current-ma", str(current * 1e3)]
    tight = worst_mpa(drive(fmu, top, current, TIGHT), reference(tmp_path, *base, *sets_of(TIGHT)))
    default = worst_mpa(drive(fmu, top, current, {}), reference(tmp_path, *base))
    print(f"{case}: FMPy vs pdl valve, worst |Δp_w| {tight:.3e} MPa at rtol 1e-10, atol 1e-12; "
          f"{default:.3e} MPa at the defaults")
    assert tight < 1e-6
    assert default < 1e-4


def test_start_values_change_the_result_as_params_do(fmu: pathlib.Path, tmp_path: pathlib.Path) -> None:
    stiff = {**TIGHT, "valve.ks": 320.0}
    run = drive(fmu, 3.5e6, 0.14, stiff)
    assert worst_mpa(run, reference(tmp_path, *sets_of(stiff))) < 1e-6
    moved = worst_mpa(run, reference(tmp_path, *sets_of(TIGHT)))
    print(f"valve.ks = 320 through a start value: moves p_w by up to {moved:.3f} MPa, as --set does")
    assert moved > 1e-3


def test_an_fmu_written_with_params_runs_them_without_start_values(tmp_path: pathlib.Path) -> None:
    # The parameters travel in resources/params.toml, so the binary runs what the description says.
    params = tmp_path / "stiff.toml"
    params.write_text("[valve]\nks = 320.0\n[solver]\nrtol = 1e-10\natol = 1e-12\n")
    path = tmp_path / "stiff.fmu"
    out = pdl_cli.run("fmu", "--model", "valve", "--params", str(params), "--out", str(path))
    assert out.returncode == 0, out.stderr
    md = read_model_description(str(path))
    start = {v.name: v.start for v in md.modelVariables}
    assert float(start["valve.ks"]) == 320.0
    err = worst_mpa(drive(path, 3.5e6, 0.14, {}), reference(tmp_path, "--params", str(params)))
    print(f"--params valve.ks = 320 written into the FMU: FMPy vs pdl valve {err:.3e} MPa")
    assert err < 1e-6


def test_a_saved_state_steps_again_to_the_same_result(fmu: pathlib.Path) -> None:
    sl = Slave(fmu, {})
    sl.s.setReal([sl.vr["current_a"], sl.vr["pm_pa"]], [0.14, 2e6])
    sl.s.exitInitializationMode()
    t = 0.0
    for _ in range(300):
        sl.s.doStep(currentCommunicationPoint=t, communicationStepSize=1e-3)
        t += 1e-3
    state = sl.s.getFMUstate()
    sl.s.doStep(currentCommunicationPoint=t, communicationStepSize=1e-3)
    first = sl.s.getReal([sl.vr["pw_pa"], sl.vr["x_m"], sl.vr["v_m_s"]])
    sl.s.setFMUstate(state)
    sl.s.doStep(currentCommunicationPoint=t, communicationStepSize=1e-3)
    second = sl.s.getReal([sl.vr["pw_pa"], sl.vr["x_m"], sl.vr["v_m_s"]])
    sl.s.freeFMUstate(state)
    sl.close()
    assert first == second


def test_bad_calls_are_errors_with_a_logged_reason_and_the_instance_stays_usable(fmu: pathlib.Path) -> None:
    logged: List[str] = []
    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    unz = extract(str(fmu))

    def logger(component: Any, instance: Any, status: int, category: Any, message: bytes) -> None:
        logged.append(message.decode() if isinstance(message, bytes) else str(message))

    from ctypes import byref
    from fmpy import calloc, free
    from fmpy.fmi2 import (fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                           fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
    from fmpy.logging import addLoggerProxy

    callbacks = fmi2CallbackFunctions()
    callbacks.logger = fmi2CallbackLoggerTYPE(logger)
    callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    # FMPy's C proxy formats the FMU's printf-style message before the Python logger sees it.
    addLoggerProxy(byref(callbacks))
    s = FMU2Slave(guid=md.guid, unzipDirectory=unz, modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName="bad")
    s.instantiate(loggingOn=False, callbacks=callbacks)
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.setReal([vr["current_a"]], [0.14])
    s.exitInitializationMode()
    cases = [
        ("NaN input", lambda: s.setReal([vr["pm_pa"]], [math.nan]), "pm_pa"),
        ("negative pressure", lambda: s.setReal([vr["pm_pa"]], [-1e5]), "pm_pa"),
        ("unknown value reference", lambda: s.getReal([99999]), "unknown value reference 99999"),
        ("zero step", lambda: s.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.0),
         "communicationStepSize"),
        ("negative step", lambda: s.doStep(currentCommunicationPoint=0.0, communicationStepSize=-1e-3),
         "communicationStepSize"),
        ("parameter after initialisation", lambda: s.setReal([vr["valve.ks"]], [320.0]),
         "before fmi2ExitInitializationMode"),
    ]
    for name, call, needle in cases:
        before = len(logged)
        with pytest.raises(Exception, match="status 3|fmi2Error|Error"):
            call()
        assert any(needle in m for m in logged[before:]), (name, logged[before:])
        print(f"{name}: fmi2Error, logged: {logged[-1]}")
    # Still usable: a good step after the bad calls.
    s.setReal([vr["pm_pa"]], [1e6])
    s.doStep(currentCommunicationPoint=0.0, communicationStepSize=1e-3)
    assert s.getReal([vr["pw_pa"]])[0] > 0.0
    s.terminate()
    s.freeInstance()
    shutil.rmtree(unz, ignore_errors=True)


# --- The braking plant's FMU (docs/model.md §12.4): the HIL plant, its ECU in the host. ---

def host_callbacks(logged: List[str]) -> Any:
    """FMI 2.0 callbacks whose logger appends each message to `logged`."""
    from ctypes import byref
    from fmpy import calloc, free
    from fmpy.fmi2 import (fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                           fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
    from fmpy.logging import addLoggerProxy

    def logger(component: Any, instance: Any, status: int, category: Any, message: bytes) -> None:
        logged.append(message.decode() if isinstance(message, bytes) else str(message))

    callbacks = fmi2CallbackFunctions()
    callbacks.logger = fmi2CallbackLoggerTYPE(logger)
    callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    # FMPy's C proxy formats the FMU's printf-style message before the Python logger sees it.
    addLoggerProxy(byref(callbacks))
    return callbacks


@pytest.fixture(scope="module")
def braking_fmu(tmp_path_factory: pytest.TempPathFactory) -> pathlib.Path:
    return write_fmu(tmp_path_factory, "braking", "2")


@pytest.fixture(scope="module", params=["2", "3"])
def braking_fmu_any(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> pathlib.Path:
    return write_fmu(tmp_path_factory, "braking", request.param)


def write_fmu(tmp_path_factory: pytest.TempPathFactory, model: str, version: str) -> pathlib.Path:
    path = tmp_path_factory.mktemp("fmu") / f"{model}{version}.fmu"
    extra = ["--scenario", "mild"] if model == "braking" else []
    out = pdl_cli.run("fmu", "--model", model, *extra, "--fmi-version", version, "--out", str(path))
    assert out.returncode == 0, out.stderr
    assert f"pdl.{model}, FMI {version}.0" in out.stderr
    return path


class BrakingHost:
    """FMPy's FMU2Slave or FMU3Slave on a braking FMU, stepped at the ECU period by a
    `pdl.hil.Ecu`: the sensors read from its outputs, each command written to its inputs by their
    bus names."""

    def __init__(self, fmu: pathlib.Path, callbacks: Any = None, log: Any = None) -> None:
        self.md = read_model_description(str(fmu))
        self.v3 = self.md.fmiVersion.startswith("3")
        self.var = {v.name: v for v in self.md.modelVariables}
        self.dir = extract(str(fmu))
        ident = self.md.coSimulation.modelIdentifier
        if self.v3:
            from fmpy.fmi3 import FMU3Slave
            self.s = FMU3Slave(guid=self.md.instantiationToken, unzipDirectory=self.dir,
                               modelIdentifier=ident, instanceName="plant")
            self.s.instantiate(loggingOn=False, logMessage=log)
            self.s.enterInitializationMode(startTime=0.0)
        else:
            self.s = FMU2Slave(guid=self.md.guid, unzipDirectory=self.dir, modelIdentifier=ident,
                               instanceName="plant")
            self.s.instantiate(loggingOn=False, callbacks=callbacks)
            self.s.setupExperiment(startTime=0.0)
            self.s.enterInitializationMode()
        self.s.exitInitializationMode()
        self.dt = float(self.md.defaultExperiment.stepSize)
        self.t = 0.0
        self.k = 0

    def get_reals(self, vrs: List[int]) -> List[float]:
        return list(self.s.getFloat64(vrs) if self.v3 else self.s.getReal(vrs))

    def set_reals(self, vrs: List[int], values: List[float]) -> None:
        (self.s.setFloat64 if self.v3 else self.s.setReal)(vrs, values)

    def set_ints(self, vrs: List[int], values: List[int]) -> None:
        (self.s.setInt32 if self.v3 else self.s.setInteger)(vrs, values)

    def step(self, t: float, h: float) -> bool:
        """Step from t by h; whether the run ended in it."""
        if self.v3:
            _, terminate, early, _ = self.s.doStep(currentCommunicationPoint=t, communicationStepSize=h)
            assert not early
            return bool(terminate)
        from fmpy.fmi1 import FMICallException
        try:
            self.s.doStep(currentCommunicationPoint=t, communicationStepSize=h)
        except FMICallException as e:
            # fmi2Discard: the car stopped inside the step.
            assert e.status == 2
            assert self.s.getBooleanStatus(3)  # fmi2Terminated
            return True
        return bool(self.s.getBoolean([self.vr("run_ended")])[0])

    def vr(self, name: str) -> int:
        return int(self.var[name].valueReference)

    def real(self, *names: str) -> List[float]:
        return self.get_reals([self.vr(n) for n in names])

    def sensors(self) -> "pdl.hil.Sensors":
        import pdl.hil
        (pm, pw, fl, rl, v, wm, tm, soc, lim) = self.real(
            "pm_pa", "pw_pa", "wheel_speed_fl_rad_s", "wheel_speed_rl_rad_s", "vehicle_speed_m_s",
            "motor_speed_rad_s", "motor_torque_nm", "battery_soc", "battery_charge_limit_a")
        return pdl.hil.Sensors(seq=self.k, t_s=self.k * self.dt, pm_pa=pm, pw_pa=pw,
                               wheel_speed_front_rad_s=fl, wheel_speed_rear_rad_s=rl,
                               vehicle_speed_m_s=v, motor_speed_rad_s=wm, motor_torque_nm=tm,
                               battery_soc=soc, battery_charge_limit_a=lim)

    def command(self, c: "pdl.hil.Command") -> None:
        reals: Dict[str, float] = {"inlet_current_a": c.inlet_current_a,
                                   "motor_torque_request_nm": c.motor_torque_request_nm,
                                   "pw_estimate_pa": c.pw_estimate_pa}
        bools: Dict[str, bool] = {"outlet_open": c.outlet_open, "pump_on": c.pump_on,
                                  "releasing": c.releasing}
        for n, (t, i) in enumerate(c.inlet_edges, start=1):
            reals[f"inlet_edge{n}_t_s"], reals[f"inlet_edge{n}_current_a"] = t, i
        for n, (t, o) in enumerate(c.outlet_edges, start=1):
            reals[f"outlet_edge{n}_t_s"] = t
            bools[f"outlet_edge{n}_open"] = o
        self.set_reals([self.vr(n) for n in reals], list(reals.values()))
        self.s.setBoolean([self.vr(n) for n in bools], list(bools.values()))
        self.set_ints([self.vr("inlet_edge_count"), self.vr("outlet_edge_count")],
                      [len(c.inlet_edges), len(c.outlet_edges)])

    def run(self, ecu: "pdl.hil.Ecu") -> int:
        """Step to the end of the run; the number of steps."""
        while True:
            self.command(ecu.step(self.sensors()))
            ended = self.step(self.t, self.dt)
            self.k += 1
            self.t = self.k * self.dt
            if ended:
                return self.k

    def close(self) -> None:
        self.s.terminate()
        self.s.freeInstance()
        shutil.rmtree(self.dir, ignore_errors=True)


def test_the_braking_fmu_passes_fmpys_validator_with_the_bus_names(braking_fmu_any: pathlib.Path) -> None:
    import pdl.hil
    problems = validate_fmu(str(braking_fmu_any))
    md = read_model_description(str(braking_fmu_any))
    print(f"validate_fmu (braking, FMI {md.fmiVersion}):", problems)
    assert problems == []
    by = {v.name: v for v in md.modelVariables}
    # Every signal of the DBC is a variable: the ECU's frames inputs, the plant's outputs.
    import cantools  # type: ignore[import-untyped]
    db = cantools.database.load_string(pdl.hil.dbc(), database_format="dbc")
    for m in db.messages:
        for s in m.signals:
            want = "input" if m.name.startswith("ECU_") else "output"
            assert by[s.name].causality == want, s.name
    ints = "Int32" if md.fmiVersion.startswith("3") else "Integer"
    assert by["outlet_open"].type == "Boolean" and by["inlet_edge_count"].type == ints
    assert {"rmse_mpa", "stop_distance_m", "run_ended", "vehicle.mass", "motor.t_peak_nm"} <= set(by)
    assert any(n.startswith("tyre.") for n in by) and any(n.startswith("battery.") for n in by)
    assert "ecu.ks" not in by and "control.release_band_pa" not in by, "the ECU's beliefs are the host's"
    assert float(md.defaultExperiment.stepSize) == 1e-3


@pytest.mark.parametrize("controller", ["pdl", "pwm"])
def test_fmpy_drives_the_braking_plant_with_pdls_ecu_to_pdl_hils_kpis(
        braking_fmu_any: pathlib.Path, controller: str) -> None:
    import pdl.hil
    host = BrakingHost(braking_fmu_any)
    steps = host.run(pdl.hil.PdlEcu(controller))
    got = dict(zip(["rmse_mpa", "stop_distance_m", "stop_time_s", "mean_decel_mps2", "regen_share",
                    "energy_recovered_wh"],
                   host.real("rmse_mpa", "stop_distance_m", "stop_time_s", "mean_decel_mps2",
                             "regen_share", "energy_recovered_wh")))
    v0 = host.real("vehicle_speed_m_s")
    host.close()
    ref = pdl_cli.json_out("hil", "--scenario", "mild", "--controller", controller, "--summary", "json")
    print(f"FMI {host.md.fmiVersion}, {controller}: {steps} FMU steps of 1 ms; " + ", ".join(
        f"{k} {got[k]:.6g} (pdl hil {ref[k]:.6g}, rel {abs(got[k] / ref[k] - 1):.1e})" for k in got))
    assert ref["v_pedal_kmh"] > 79.0, "a stop from 80 km/h"
    assert v0[0] < 0.5, "the car stopped"
    for k, v in got.items():
        assert abs(v / ref[k] - 1.0) < 0.01, (k, v, ref[k])


def test_a_saved_braking_state_steps_again_to_the_same_result(braking_fmu_any: pathlib.Path) -> None:
    import pdl.hil
    host = BrakingHost(braking_fmu_any)
    ecu = pdl.hil.PdlEcu("pdl")
    for _ in range(2000):
        host.command(ecu.step(host.sensors()))
        host.step(host.t, host.dt)
        host.k += 1
        host.t = host.k * host.dt
    state = host.s.getFMUState() if host.v3 else host.s.getFMUstate()
    c = pdl.hil.Command(inlet_current_a=0.12, motor_torque_request_nm=40.0)
    names = ("pm_pa", "pw_pa", "vehicle_speed_m_s", "motor_torque_nm", "rmse_mpa")
    outs = []
    for _ in range(2):
        for k in range(50):
            host.command(c)
            host.step(host.t + k * host.dt, host.dt)
        outs.append(host.real(*names))
        (host.s.setFMUState if host.v3 else host.s.setFMUstate)(state)
    (host.s.freeFMUState if host.v3 else host.s.freeFMUstate)(state)
    host.close()
    print("after 2 s and 50 ms more, twice:", outs[0])
    assert outs[0] == outs[1]
    assert outs[0][0] > 1e6


def test_bad_calls_to_the_braking_fmu_are_errors_with_a_logged_reason(braking_fmu: pathlib.Path) -> None:
    logged: List[str] = []
    host = BrakingHost(braking_fmu, host_callbacks(logged))
    s, vr = host.s, host.vr
    cases = [
        ("NaN input", lambda: s.setReal([vr("inlet_current_a")], [math.nan]), "inlet_current_a"),
        ("an edge count of 3", lambda: s.setInteger([vr("inlet_edge_count")], [3]), "[0, 2]"),
        ("a Boolean written as a Real", lambda: s.setReal([vr("pump_on")], [1.0]), "is a Boolean"),
        ("unknown value reference", lambda: s.getReal([99999]), "unknown value reference 99999"),
        ("an output set", lambda: s.setReal([vr("pm_pa")], [1e6]), "is an output"),
        ("zero step", lambda: s.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.0),
         "communicationStepSize"),
        ("negative step", lambda: s.doStep(currentCommunicationPoint=0.0, communicationStepSize=-1e-3),
         "communicationStepSize"),
        ("a step of 1.5 ECU periods", lambda: s.doStep(currentCommunicationPoint=0.0,
                                                      communicationStepSize=1.5e-3), "whole number"),
        ("parameter after initialisation", lambda: s.setReal([vr("vehicle.mass")], [1500.0]),
         "before fmi2ExitInitializationMode"),
    ]
    for name, call, needle in cases:
        before = len(logged)
        with pytest.raises(Exception, match="status 3"):
            call()
        assert any(needle in m for m in logged[before:]), (name, logged[before:])
        print(f"braking, {name}: fmi2Error, logged: {logged[-1]}")
    # An edge outside its period is refused at the step, which leaves the plant where it was.
    s.setReal([vr("inlet_edge1_t_s"), vr("inlet_edge1_current_a")], [0.5, 0.1])
    s.setInteger([vr("inlet_edge_count")], [1])
    with pytest.raises(Exception, match="status 3"):
        s.doStep(currentCommunicationPoint=0.0, communicationStepSize=1e-3)
    assert "edge" in logged[-1], logged[-1]
    print(f"braking, an edge outside its period: fmi2Error, logged: {logged[-1]}")
    assert s.getRealStatus(2) == 0.0  # fmi2LastSuccessfulTime: nothing moved
    s.setInteger([vr("inlet_edge_count")], [0])
    # Still usable: the run goes on.
    s.doStep(currentCommunicationPoint=0.0, communicationStepSize=5e-3)
    assert s.getRealStatus(2) == pytest.approx(5e-3, abs=1e-15)
    host.close()


# --- FMI 3.0 (docs/model.md §12.3): the same instances behind fmi3Functions.h. ---

@pytest.fixture(scope="module")
def valve3(tmp_path_factory: pytest.TempPathFactory) -> pathlib.Path:
    return write_fmu(tmp_path_factory, "valve", "3")


def test_the_fmi3_valve_passes_fmpys_validator(valve3: pathlib.Path) -> None:
    problems = validate_fmu(str(valve3))
    print("validate_fmu (valve, FMI 3.0):", problems)
    assert problems == []
    md = read_model_description(str(valve3))
    assert md.fmiVersion == "3.0"
    by = {v.name: v for v in md.modelVariables}
    assert by["time"].causality == "independent"
    assert by["pm_rate_pa_s"].causality == "input" and by["mode"].type == "Int32"
    assert md.coSimulation.canGetAndSetFMUstate


@pytest.mark.parametrize("case,top,current", [("fig7", 3.5e6, 0.14), ("fig9", 3.0e6, 0.19)])
def test_fmi3_at_1_ms_follows_pdl_valve(valve3: pathlib.Path, tmp_path: pathlib.Path, case: str,
                                        top: float, current: float) -> None:
    base = ["--pm-mpa", str(top * 1e-6), "--current-ma", str(current * 1e3)]
    err = worst_mpa(drive(valve3, top, current, TIGHT), reference(tmp_path, *base, *sets_of(TIGHT)))
    print(f"{case}: FMI 3.0 FMU3Slave vs pdl valve, worst |Δp_w| {err:.3e} MPa at rtol 1e-10, atol 1e-12")
    assert err < 1e-6


def test_fmi3_state_and_bad_calls(valve3: pathlib.Path) -> None:
    from fmpy.fmi1 import FMICallException
    sl = Slave(valve3, {})
    s, vr = sl.s, sl.vr
    s.setFloat64([vr["current_a"], vr["pm_pa"]], [0.14, 2e6])
    s.exitInitializationMode()
    for k in range(300):
        s.doStep(currentCommunicationPoint=k * 1e-3, communicationStepSize=1e-3)
    state = s.getFMUState()
    outs = []
    for _ in range(2):
        s.doStep(currentCommunicationPoint=0.3, communicationStepSize=1e-3)
        outs.append(s.getFloat64([vr["pw_pa"], vr["x_m"], vr["v_m_s"]]))
        s.setFMUState(state)
    s.freeFMUState(state)
    assert outs[0] == outs[1]
    cases = [
        ("NaN input", lambda: s.setFloat64([vr["pm_pa"]], [math.nan]), "pm_pa"),
        ("negative pressure", lambda: s.setFloat64([vr["pm_pa"]], [-1e5]), "pm_pa"),
        ("unknown value reference", lambda: s.getFloat64([99999]), "unknown value reference 99999"),
        ("an Int32 read as a Float64", lambda: s.getFloat64([vr["mode"]]), "is an Int32, not a Float64"),
        ("zero step", lambda: s.doStep(currentCommunicationPoint=0.3, communicationStepSize=0.0),
         "communicationStepSize"),
        ("negative step", lambda: s.doStep(currentCommunicationPoint=0.3, communicationStepSize=-1e-3),
         "communicationStepSize"),
        ("parameter after initialisation", lambda: s.setFloat64([vr["valve.ks"]], [320.0]),
         "before fmi3ExitInitializationMode"),
        ("event mode", lambda: s.enterEventMode(), "hasEventMode is false"),
    ]
    for name, call, needle in cases:
        before = len(sl.logged)
        with pytest.raises(FMICallException, match="status 3"):
            call()
        assert any(needle in m for m in sl.logged[before:]), (name, sl.logged[before:])
        print(f"FMI 3.0, {name}: fmi3Error, logged: {sl.logged[-1]}")
    s.doStep(currentCommunicationPoint=0.3, communicationStepSize=1e-3)
    assert s.getFloat64([vr["pw_pa"]])[0] > 0.0
    sl.close()
    # An importer that asks for Event Mode gets no instance, and a logged reason.
    with pytest.raises(Exception):
        Slave(valve3, {}, eventModeUsed=True)


@pytest.mark.parametrize("case,top,current", [("fig7", 3.5e6, 0.14), ("fig9", 3.0e6, 0.19)])
def test_fmpy_simulate_fmu_of_the_fmi3_valve_follows_pdl_valve(valve3: pathlib.Path, tmp_path: pathlib.Path,
                                                               case: str, top: float, current: float) -> None:
    # FMPy's own driver: the inputs as a table it interpolates at each communication point, the
    # ramp's rate a step input (its value just after 0.1 s and 0.6 s, as FMPy takes a repeated
    # time), the tolerances as start values. FMPy passes the default experiment's tolerance
    # (1e-6) to fmi3EnterInitializationMode after the start values: the explicit solver.rtol
    # start value must still win (with the tolerance winning, the error was 5.5e-7 MPa).
    import numpy as np
    from fmpy import simulate_fmu
    rate = top / 0.5
    signals = np.array(
        [(0.0, 0.0, 0.0, current), (0.1, 0.0, 0.0, current), (0.1, 0.0, rate, current),
         (0.6, top, rate, current), (0.6, top, 0.0, current), (1.5, top, 0.0, current)],
        dtype=[("time", np.float64), ("pm_pa", np.float64), ("pm_rate_pa_s", np.float64),
               ("current_a", np.float64)])
    result = simulate_fmu(str(valve3), start_time=0.0, stop_time=1.5, step_size=1e-3, output_interval=1e-3,
                          input=signals, start_values=TIGHT, output=["pw_pa"])
    run = [(float(t), float(pw)) for t, pw in zip(result["time"], result["pw_pa"])]
    base = ["--pm-mpa", str(top * 1e-6), "--current-ma", str(current * 1e3)]
    err = worst_mpa(run, reference(tmp_path, *base, *sets_of(TIGHT)))
    print(f"{case}: fmpy.simulate_fmu (FMI 3.0) vs pdl valve over {len(run)} points, worst |Δp_w| {err:.3e} MPa")
    assert len(run) == 1501
    assert err < 1e-8
