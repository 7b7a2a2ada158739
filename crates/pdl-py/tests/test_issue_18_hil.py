"""Issue 18: a Python ECU against `pdl plant --udp` on the loopback (docs/hil.md). Every plant
binds 127.0.0.1 on a port the kernel picks; every run ends by itself (the car's stop, or a
time-out)."""

import json
import math
import os
import pathlib
import re
import socket
import struct
import subprocess
import sys
from typing import Any, Dict, List, Tuple

import pytest

import pdl
import pdl.hil
import pdl_cli

REPO = pathlib.Path(__file__).resolve().parents[3]


class PlantProcess:
    """A `pdl plant` on a free loopback port, its address read from its first line."""

    def __init__(self, tmp: pathlib.Path, *extra: str) -> None:
        exe = os.environ.get("PDL_CLI")
        if not exe:
            pytest.skip("PDL_CLI not set (scripts/test-all sets it)")
        self.proc = subprocess.Popen(
            [exe, "plant", "--udp", "127.0.0.1:0", "--summary", "json", "--quiet", *extra],
            cwd=tmp,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        assert self.proc.stderr is not None
        line = self.proc.stderr.readline()
        m = re.search(r"on udp (\S+),", line)
        assert m, line
        self.address = m.group(1)

    def finish(self) -> Tuple[Dict[str, Any], str]:
        out, err = self.proc.communicate(timeout=120)
        assert self.proc.returncode == 0, err
        return json.loads(out), err


def test_pdl_ecu_from_python_reproduces_pdl_hil_to_the_bit(tmp_path: pathlib.Path) -> None:
    for controller in ["pdl", "pwm"]:
        plant = PlantProcess(tmp_path, "--out", "plant.csv", "--stats", "stats.json")
        answered = pdl.hil.PdlEcu(controller).run(plant.address)
        over_udp, _ = plant.finish()
        one_process = pdl_cli.json_out("hil", "--scenario", "mild", "--controller", controller, "--out",
                                       str(tmp_path / "hil.csv"), "--summary", "json")
        for key in ["rmse_mpa", "stop_distance_m", "energy_recovered_wh", "steps", "events"]:
            assert over_udp[key] == one_process[key], (controller, key)
        assert (tmp_path / "plant.csv").read_bytes() == (tmp_path / "hil.csv").read_bytes()
        stats = json.loads((tmp_path / "stats.json").read_text())
        assert answered == stats["counters"]["received"] == stats["counters"]["steps"]
        # The library's own run agrees too.
        lib = pdl.simulate_braking("mild", controller)
        assert lib.summary["rmse_mpa"] == over_udp["rmse_mpa"]


KILLED_ECU = """
import os, signal, sys
import pdl.hil

class Dies(pdl.hil.PdlEcu):
    def step(self, s):
        if s.t_s >= 3.0:
            os.kill(os.getpid(), signal.SIGKILL)
        return super().step(s)

Dies().run(sys.argv[1])
"""


def test_a_python_ecu_killed_at_3_s_leaves_the_plant_safe_and_the_car_stops(tmp_path: pathlib.Path) -> None:
    plant = PlantProcess(tmp_path, "--stats", "stats.json", "--command-timeout-s", "0.1")
    ecu = subprocess.run([sys.executable, "-c", KILLED_ECU, plant.address], capture_output=True, timeout=120)
    assert ecu.returncode == -9, ecu.stderr
    summary, _ = plant.finish()
    stats = json.loads((tmp_path / "stats.json").read_text())
    last, safe = stats["last_received_s"], stats["first_safe_s"]
    print(f"killed at 3 s: last command {last:.3f} s, safe from {safe:.3f} s, "
          f"stop distance {summary['stop_distance_m']:.2f} m")
    assert abs(last - 2.999) < 1e-9
    assert safe - last <= 0.010 + 1e-9
    assert summary["stopped"] is True
    assert stats["counters"]["watchdog_trips"] == 1


def five_line_ecu() -> str:
    """The five-line ECU of docs/hil.md, as the document gives it."""
    text = (REPO / "docs" / "hil.md").read_text()
    m = re.search(r"<!-- five-line ECU -->\s*```python\n(.*?)```", text, re.S)
    assert m, "docs/hil.md holds the five-line ECU"
    return m.group(1)


def test_the_five_line_ecu_of_the_docs_brakes_the_car(tmp_path: pathlib.Path) -> None:
    code = five_line_ecu()
    assert len([l for l in code.splitlines() if l.strip()]) <= 6, code
    plant = PlantProcess(tmp_path, "--stats", "stats.json")
    run = subprocess.run([sys.executable, "-c", code.replace("127.0.0.1:9870", plant.address)],
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    summary, _ = plant.finish()
    stats = json.loads((tmp_path / "stats.json").read_text())
    print(f"five-line ECU: stop {summary['stop_distance_m']:.1f} m, regen share {summary['regen_share']:.2f}")
    assert summary["stopped"] is True
    assert summary["regen_share"] > 0.1
    assert stats["counters"]["malformed"] == 0


def test_cantools_reads_the_plants_frames_and_drives_it_from_the_dbc(tmp_path: pathlib.Path) -> None:
    """The DBC describes the datagram's frames: cantools decodes the plant's sensors, and a
    command encoded by cantools alone is one the plant accepts."""
    cantools = pytest.importorskip("cantools")
    db = cantools.database.load_string(pdl.hil.dbc(), database_format="dbc")
    assert pdl.hil.dbc() == (REPO / "docs" / "pdl-hil.dbc").read_text()
    plant = PlantProcess(tmp_path, "--stats", "stats.json", "--watchdog-periods", "1000000")
    host, port = plant.address.rsplit(":", 1)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        answered = drive_with_cantools(db, s, host, int(port))
    summary, _ = plant.finish()
    stats = json.loads((tmp_path / "stats.json").read_text())
    c = stats["counters"]
    # Every period got its command (lockstep). A sample that waited past --retransmit-s (50 ms:
    # a loaded machine, cantools in Python) was sent again, and this driver answers every copy:
    # the plant counts the second answer as a duplicate (or late, once it has moved on).
    assert c["malformed"] == 0 and c["received"] == c["steps"], c
    assert c["received"] + c["duplicate"] + c["late"] == answered, (c, answered)
    assert summary["stopped"] is True and summary["regen_share"] < 1e-6


def drive_with_cantools(db: Any, s: socket.socket, host: str, port: int) -> int:
    """Answer every sample of the plant at `host:port` with a conventional brake (inlet open,
    no torque) encoded by cantools from the DBC alone; the samples answered."""
    s.bind(("127.0.0.1", 0))
    s.settimeout(10.0)
    s.sendto(b"PDLH" + struct.pack("<HBBQd", 1, 1, 0, 0, 0.0), (host, port))
    answered = 0
    p0 = pdl.Params()
    while True:
        data, _ = s.recvfrom(2048)
        magic, version, kind, nframes, seq, t_s = struct.unpack_from("<4sHBBQd", data)
        assert (magic, version) == (b"PDLH", 1)
        if kind == 4:
            break
        assert kind == 2 and nframes == 3
        signals: Dict[str, float] = {}
        for i in range(nframes):
            can_id, length, flags = struct.unpack_from("<IBB", data, 24 + 72 * i)
            assert flags & 0x04, "a CAN FD frame"
            payload = data[24 + 72 * i + 8: 24 + 72 * i + 8 + length]
            signals.update(db.decode_message(can_id, payload))
        if seq == 0:
            assert signals["pm_pa"] == 0.0 and signals["pw_valid"] == 1
            assert math.isclose(signals["vehicle_speed_m_s"] * 3.6, p0.vehicle.v0_kmh)
            assert signals["wheel_speed_fl_rad_s"] == signals["wheel_speed_fr_rad_s"]
        # A conventional brake, encoded by cantools from the DBC alone: inlet open, no torque.
        frames: List[bytes] = []
        for name, values in [
            ("ECU_Inlet", {"inlet_current_a": 0.0, "inlet_edge1_t_s": 0.0, "inlet_edge1_current_a": 0.0,
                           "inlet_edge2_t_s": 0.0, "inlet_edge2_current_a": 0.0, "inlet_edge_count": 0}),
            ("ECU_Outlet", {"outlet_edge1_t_s": 0.0, "outlet_edge2_t_s": 0.0, "outlet_open": 0,
                            "outlet_edge1_open": 0, "outlet_edge2_open": 0, "outlet_edge_count": 0}),
            ("ECU_Motor", {"motor_torque_request_nm": 0.0, "pump_on": 0}),
            ("ECU_Report", {"pw_estimate_pa": 0.0, "releasing": 0}),
        ]:
            m = db.get_message_by_name(name)
            payload = m.encode(values)
            frames.append(struct.pack("<IBBxx", m.frame_id, m.length, 0x04) + payload.ljust(64, b"\0"))
        s.sendto(b"PDLH" + struct.pack("<HBBQd", 1, 3, 4, seq, t_s) + b"".join(frames), (host, port))
        answered += 1
    return answered


def test_bad_commands_raise_typed_picklable_errors() -> None:
    import pickle

    with pytest.raises(pdl.ParamError, match="address"):
        pdl.hil.Plant("nowhere")
    ctrl = pdl._pdl.HilController(pdl.Params()._inner, "pdl")
    with pytest.raises(pdl.ParamError, match="sensors"):
        ctrl.step(0, {"t_s": 0.0})
    link = pdl._pdl.HilLink("127.0.0.1:9")
    with pytest.raises(pdl.ParamError, match="unknown key"):
        link.send(0, 0.0, {"torque": 1.0})
    with pytest.raises(pdl.ParamError, match="inlet_edges"):
        link.send(0, 0.0, {"inlet_edges": [(0.1, 1.0)] * 3})
    with pytest.raises(pdl.HilError, match="timeout_s = 0.05"):
        link.next(0.05)
    e = pickle.loads(pickle.dumps(pdl.HilError("x")))
    assert isinstance(e, pdl.HilError) and isinstance(e, pdl.PdlError)
