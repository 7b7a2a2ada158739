"""A brake ECU in Python for ``pdl plant --udp`` (docs/hil.md).

Subclass :class:`Ecu`, write :meth:`Ecu.step`, and run it against a plant::

    import pdl.hil

    class Brake(pdl.hil.Ecu):
        def step(self, s):
            return pdl.hil.Command(motor_torque_request_nm=min(100.0, 2e-5 * s.pm_pa))

    Brake().run("127.0.0.1:9870")

:class:`PdlEcu` is pdl's own controller (PDL or PWM) run from Python: against a lockstep plant
it gives ``pdl hil``'s run to the bit. Everything is SI, named as in docs/pdl-hil.dbc.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Dict, Iterator, Optional, Tuple

from . import _pdl
from ._pdl import HilError

__all__ = ["Sensors", "Command", "Plant", "Ecu", "PdlEcu", "HilError", "dbc"]


@dataclass(frozen=True)
class Sensors:
    """What the plant's sensors read at sample ``seq`` (SI). ``pw_pa`` is NaN where the plant
    has no wheel-pressure sensor (``pdl plant --no-pw-sensor``)."""

    seq: int
    t_s: float
    pm_pa: float
    pw_pa: float
    wheel_speed_front_rad_s: float
    wheel_speed_rear_rad_s: float
    vehicle_speed_m_s: float
    motor_speed_rad_s: float
    motor_torque_nm: float
    battery_soc: float
    battery_charge_limit_a: float

    def _dict(self) -> Dict[str, float]:
        d = dict(self.__dict__)
        del d["seq"]
        return d


@dataclass(frozen=True)
class Command:
    """One ECU period's command. Left out, a field is the safe state's: inlet de-energised
    (open), outlet shut, no torque, pump off. ``inlet_edges`` and ``outlet_edges`` are up to two
    ``(t_s, value)`` changes strictly inside the period (a PWM edge, a pulse); the outlet acts
    ``outlet.delay_s`` after its command. ``pw_estimate_pa`` and ``releasing`` are the ECU's
    report, for the plant's KPIs only."""

    inlet_current_a: float = 0.0
    motor_torque_request_nm: float = 0.0
    outlet_open: bool = False
    pump_on: bool = False
    inlet_edges: Tuple[Tuple[float, float], ...] = ()
    outlet_edges: Tuple[Tuple[float, bool], ...] = ()
    pw_estimate_pa: float = math.nan
    releasing: bool = False

    def _dict(self) -> Dict[str, Any]:
        d = dict(self.__dict__)
        d["inlet_edges"] = [tuple(e) for e in self.inlet_edges]
        d["outlet_edges"] = [tuple(e) for e in self.outlet_edges]
        return d

    @staticmethod
    def _of(d: Dict[str, Any]) -> "Command":
        return Command(
            inlet_current_a=d["inlet_current_a"],
            motor_torque_request_nm=d["motor_torque_request_nm"],
            outlet_open=d["outlet_open"],
            pump_on=d["pump_on"],
            inlet_edges=tuple(tuple(e) for e in d["inlet_edges"]),
            outlet_edges=tuple(tuple(e) for e in d["outlet_edges"]),
            pw_estimate_pa=d["pw_estimate_pa"],
            releasing=d["releasing"],
        )


class Plant:
    """A link to a ``pdl plant --udp`` at ``address`` (``"127.0.0.1:9870"``): iterate it for the
    sensors of each sample, answer each with :meth:`send`. Waiting longer than ``timeout_s`` for
    the plant raises :class:`HilError`."""

    def __init__(self, address: str, timeout_s: float = 30.0) -> None:
        self._link = _pdl.HilLink(address)
        self.timeout_s = timeout_s

    def __iter__(self) -> Iterator[Sensors]:
        while True:
            got = self._link.next(self.timeout_s)
            if got is None:
                return
            seq, s = got
            yield Sensors(seq=seq, **s)

    def send(self, sensors: Sensors, command: Command) -> None:
        """Send ``command`` as the answer to ``sensors``."""
        if not isinstance(command, Command):
            raise _pdl.ParamError(f"command must be a pdl.hil.Command, not {type(command).__name__}")
        self._link.send(sensors.seq, sensors.t_s, command._dict())


class Ecu:
    """An ECU: subclass it and write :meth:`step`. :meth:`run` answers every sample of a plant
    until its end; the same sample sent again (a lost answer) gets the same command again."""

    def step(self, sensors: Sensors) -> Command:
        """The command for the period from ``sensors.t_s``."""
        raise NotImplementedError("write step(self, sensors) -> pdl.hil.Command in your Ecu")

    def run(self, address: str, timeout_s: float = 30.0) -> int:
        """Run against the plant at ``address`` until it ends; the number of samples answered."""
        plant = Plant(address, timeout_s)
        last: Optional[Tuple[Sensors, Command]] = None
        answered = 0
        for s in plant:
            if last is not None and s.seq <= last[0].seq:
                if s.seq == last[0].seq:
                    plant.send(s, last[1])
                continue
            c = self.step(s)
            plant.send(s, c)
            last = (s, c)
            answered += 1
        return answered


class PdlEcu(Ecu):
    """pdl's own ECU, ``controller`` ``"pdl"`` or ``"pwm"``, with the ECU's parameters
    ``params`` (its ``control.*`` and ``ecu.*``; the defaults if None)."""

    def __init__(self, controller: str = "pdl", params: Any = None) -> None:
        from . import Params

        p = params if params is not None else Params()
        if not isinstance(p, Params):
            raise _pdl.ParamError(f"params must be a pdl.Params, not {type(p).__name__}")
        self._controller = _pdl.HilController(p._inner, controller)

    def step(self, sensors: Sensors) -> Command:
        return Command._of(self._controller.step(sensors.seq, sensors._dict()))


def dbc() -> str:
    """The protocol's frames as DBC text (docs/pdl-hil.dbc), for ``cantools``."""
    return _pdl.hil_dbc()

