"""The cost of a 1 ms FMU step as a Python host pays it: FMPy's FMU2Slave / FMU3Slave driving
the valve FMU (fig7, 1 500 steps, the ramp's slope set each step) and the braking FMU (the mild
stop, 10 477 steps, pdl's ECU from Python, the sensors read and the command written by name).
The best of three runs of each; BENCHMARKS.md ("FMU") has the numbers and the command:

    cargo build --release -p pdl-cli -p pdl-fmi
    target/py-venv/bin/python benches/fmu_fmpy.py target/release/pdl
"""

import pathlib
import shutil
import subprocess
import sys
import tempfile
import time
from typing import Any, Dict, List

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave

import pdl.hil


def slave(fmu: pathlib.Path) -> Any:
    md = read_model_description(str(fmu))
    unz = extract(str(fmu))
    v3 = md.fmiVersion.startswith("3")
    cls = FMU3Slave if v3 else FMU2Slave
    s = cls(guid=md.instantiationToken if v3 else md.guid, unzipDirectory=unz,
            modelIdentifier=md.coSimulation.modelIdentifier, instanceName="bench")
    s.instantiate()
    if v3:
        s.enterInitializationMode(startTime=0.0)
    else:
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
    s.vr = {v.name: v.valueReference for v in md.modelVariables}
    s.v3, s.unz, s.dt = v3, unz, float(md.defaultExperiment.stepSize)
    return s


def close(s: Any) -> None:
    s.terminate()
    s.freeInstance()
    shutil.rmtree(s.unz, ignore_errors=True)


def valve(fmu: pathlib.Path) -> float:
    s = slave(fmu)
    get, put = (s.getFloat64, s.setFloat64) if s.v3 else (s.getReal, s.setReal)
    put([s.vr["current_a"]], [0.14])
    s.exitInitializationMode()
    start = time.perf_counter()
    for k in range(1500):
        t = k * 1e-3
        v, d = (0.0, 0.0) if t < 0.1 - 1e-12 else ((7e6 * (t - 0.1), 7e6) if t < 0.6 - 1e-12 else (3.5e6, 0.0))
        if s.v3:
            put([s.vr["pm_pa"], s.vr["pm_rate_pa_s"]], [v, d])
        else:
            put([s.vr["pm_pa"]], [v])
            s.setRealInputDerivatives([s.vr["pm_pa"]], [1], [d])
        s.doStep(currentCommunicationPoint=t, communicationStepSize=1e-3)
        get([s.vr["pw_pa"]])
    elapsed = time.perf_counter() - start
    close(s)
    return elapsed / 1500


SENSORS = ["pm_pa", "pw_pa", "wheel_speed_fl_rad_s", "wheel_speed_rl_rad_s", "vehicle_speed_m_s",
           "motor_speed_rad_s", "motor_torque_nm", "battery_soc", "battery_charge_limit_a"]


def braking(fmu: pathlib.Path) -> float:
    from fmpy.fmi1 import FMICallException
    s = slave(fmu)
    s.exitInitializationMode()
    get, put = (s.getFloat64, s.setFloat64) if s.v3 else (s.getReal, s.setReal)
    put_int = s.setInt32 if s.v3 else s.setInteger
    ecu = pdl.hil.PdlEcu("pdl")
    sensors = [s.vr[n] for n in SENSORS]
    k, steps = 0, 0
    start = time.perf_counter()
    while True:
        r = get(sensors)
        sen = pdl.hil.Sensors(seq=k, t_s=k * s.dt, pm_pa=r[0], pw_pa=r[1], wheel_speed_front_rad_s=r[2],
                              wheel_speed_rear_rad_s=r[3], vehicle_speed_m_s=r[4], motor_speed_rad_s=r[5],
                              motor_torque_nm=r[6], battery_soc=r[7], battery_charge_limit_a=r[8])
        c = ecu.step(sen)
        reals: Dict[str, float] = {"inlet_current_a": c.inlet_current_a,
                                   "motor_torque_request_nm": c.motor_torque_request_nm,
                                   "pw_estimate_pa": c.pw_estimate_pa}
        for n, (te, i) in enumerate(c.inlet_edges, start=1):
            reals[f"inlet_edge{n}_t_s"], reals[f"inlet_edge{n}_current_a"] = te, i
        bools: Dict[str, bool] = {"outlet_open": c.outlet_open, "pump_on": c.pump_on, "releasing": c.releasing}
        for n, (te, o) in enumerate(c.outlet_edges, start=1):
            reals[f"outlet_edge{n}_t_s"] = te
            bools[f"outlet_edge{n}_open"] = o
        put([s.vr[n] for n in reals], list(reals.values()))
        s.setBoolean([s.vr[n] for n in bools], list(bools.values()))
        put_int([s.vr["inlet_edge_count"], s.vr["outlet_edge_count"]], [len(c.inlet_edges), len(c.outlet_edges)])
        steps += 1
        try:
            out = s.doStep(currentCommunicationPoint=k * s.dt, communicationStepSize=s.dt)
        except FMICallException:
            break  # FMI 2.0: fmi2Discard, the car stopped inside the step
        k += 1
        if s.v3 and out[1]:
            break
    elapsed = time.perf_counter() - start
    close(s)
    return elapsed / steps


def main() -> None:
    pdl_exe = sys.argv[1] if len(sys.argv) > 1 else "target/release/pdl"
    tmp = pathlib.Path(tempfile.mkdtemp())
    rows: List[str] = []
    for version in ["2", "3"]:
        for model, run in [("valve", valve), ("braking", braking)]:
            fmu = tmp / f"{model}{version}.fmu"
            extra = ["--scenario", "mild"] if model == "braking" else []
            subprocess.run([pdl_exe, "fmu", "--model", model, "--fmi-version", version, *extra, "--out", str(fmu)],
                           check=True, capture_output=True)
            best = min(run(fmu) for _ in range(3))
            rows.append(f"| FMI {version}.0 | {model} | {best * 1e6:.1f} µs |")
    shutil.rmtree(tmp, ignore_errors=True)
    print("| standard | model | per 1 ms step through FMPy (best of 3) |\n|---|---|---|")
    print("\n".join(rows))


if __name__ == "__main__":
    main()
