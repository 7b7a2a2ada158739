"""pdl: simulation of pressure-difference-limiting (PDL) brake valves and regenerative braking.

After Lv et al. (2014), Proc IMechE Part D 228(6):649-662. SI units inside; every output name
carries its unit (``dp_final_mpa``, ``t_s``).

>>> import pdl
>>> r = pdl.simulate_valve()
>>> round(r.summary["dp_final_mpa"], 2)
1.16
"""

from __future__ import annotations

from typing import Any, Dict, Iterator, List, Optional, Tuple

import numpy as np

from . import _pdl
from ._pdl import ParamError, PdlError, SolverError

__version__: str = _pdl.__version__

__all__ = [
    "Params",
    "ValveResult",
    "HilResult",
    "simulate_valve",
    "simulate_hil",
    "PdlError",
    "ParamError",
    "SolverError",
]


class _Section:
    """Attribute access to one section of a :class:`Params` (``p.valve.ks``)."""

    __slots__ = ("_params", "_prefix")

    def __init__(self, params: "Params", prefix: str) -> None:
        object.__setattr__(self, "_params", params)
        object.__setattr__(self, "_prefix", prefix)

    def _path(self, name: str) -> str:
        return f"{self._prefix}.{name}"

    def __getattr__(self, name: str) -> Any:
        path = self._path(name)
        if any(p.startswith(path + ".") for p, _ in _pdl._Params.paths()):
            return _Section(self._params, path)
        return self._params[path]

    def __setattr__(self, name: str, value: float) -> None:
        self._params[self._path(name)] = value

    def __dir__(self) -> List[str]:
        head = self._prefix + "."
        return sorted({p[len(head):].split(".")[0] for p, _ in _pdl._Params.paths() if p.startswith(head)})

    def __repr__(self) -> str:
        return f"<pdl.Params section {self._prefix!r}>"


class Params:
    """The full parameter tree with MODEL.md's defaults (SI units, unit in every name).

    Values are read and written by dotted path or a unique suffix of one (``p["valve.ks"]``,
    ``p["ks"]``) or as attributes (``p.valve.ks``). Every write is validated at once: an unknown
    name, a wrong type, NaN or a value outside the physical range raises :class:`ParamError`
    and leaves the parameters unchanged.
    """

    __slots__ = ("_inner",)

    def __init__(self, values: Optional[Dict[str, float]] = None) -> None:
        self._inner = _pdl._Params()
        if values:
            self.update(values)

    @classmethod
    def from_toml(cls, path: str) -> "Params":
        """Read a (possibly partial) TOML parameter file over the defaults."""
        try:
            with open(path, encoding="utf-8") as f:
                text = f.read()
        except OSError as e:
            raise ParamError(f"{path}: {e.strerror}") from None
        return cls._wrap(_pdl._Params.from_toml_str(text, str(path)))

    @classmethod
    def from_toml_str(cls, text: str) -> "Params":
        """Parse a (possibly partial) TOML document over the defaults."""
        return cls._wrap(_pdl._Params.from_toml_str(text))

    @classmethod
    def _wrap(cls, inner: Any) -> "Params":
        p = cls.__new__(cls)
        p._inner = inner
        return p

    def to_toml(self, path: Optional[str] = None) -> str:
        """The full parameter set as TOML; also written to ``path`` if given."""
        text: str = self._inner.to_toml()
        if path is not None:
            with open(path, "w", encoding="utf-8") as f:
                f.write(text)
        return text

    def copy(self) -> "Params":
        """An independent copy."""
        return Params.from_toml_str(self._inner.to_toml())

    def update(self, values: Dict[str, float]) -> None:
        """Set several values at once, validated together (all or none)."""
        self._inner.update(dict(values))

    def validate(self) -> None:
        """Raise :class:`ParamError` if any field is outside its physical range."""
        self._inner.validate()

    @staticmethod
    def paths() -> List[Tuple[str, str]]:
        """Every scalar parameter path with its SI unit."""
        return list(_pdl._Params.paths())

    @staticmethod
    def resolve(name: str) -> str:
        """The full dotted path a name or unique suffix stands for."""
        return str(_pdl._Params.resolve(name))

    def __getitem__(self, path: str) -> float:
        if not isinstance(path, str):
            raise ParamError(f"{path!r}: parameter names are strings like 'valve.ks'")
        return float(self._inner.get(path))

    def __setitem__(self, path: str, value: float) -> None:
        if not isinstance(path, str):
            raise ParamError(f"{path!r}: parameter names are strings like 'valve.ks'")
        self._inner.set(path, value)

    def __getattr__(self, name: str) -> _Section:
        if name.startswith("_"):
            raise AttributeError(name)
        if not any(p.startswith(name + ".") for p, _ in _pdl._Params.paths()):
            raise AttributeError(f"Params has no section {name!r}")
        return _Section(self, name)

    def __iter__(self) -> Iterator[str]:
        return (p for p, _ in _pdl._Params.paths())

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Params) and bool(self._inner == other._inner)

    def __repr__(self) -> str:
        return "pdl.Params(<%d parameters; p.to_toml() shows them>)" % len(_pdl._Params.paths())


class _Result:
    """What a run returns: ``summary`` (the KPIs, the CLI's names) and ``stats``."""

    _COUNTS = ("openings", "steps", "rhs_evals")

    def __init__(self, raw: Dict[str, Any]) -> None:
        summary = dict(raw["summary"])
        for key in self._COUNTS:
            if key in summary:
                summary[key] = int(summary[key])
        if "stopped" in summary:
            summary["stopped"] = bool(summary["stopped"])
        self.summary: Dict[str, Any] = summary
        self.stats: Dict[str, Any] = dict(raw["stats"])

    def __repr__(self) -> str:
        keys = ", ".join(f"{k}={v:.6g}" for k, v in list(self.summary.items())[:3])
        return f"{type(self).__name__}({keys}, ...)"


class ValveResult(_Result):
    """A valve trajectory: ``t`` (s) and named arrays with the unit in the name (``x_mm``,
    ``pw_mpa``, ...), ``events`` (time and kind of every located event), ``summary``, ``stats``."""

    def __init__(self, raw: Dict[str, Any]) -> None:
        super().__init__(raw)
        self.arrays: Dict[str, Any] = dict(raw["arrays"])
        self.t: np.ndarray = self.arrays["t_s"]
        self.events: List[Tuple[float, str]] = list(zip(raw["events_t_s"].tolist(), raw["events_kind"]))
        self.t_events: Dict[str, np.ndarray] = {}
        for t, kind in self.events:
            self.t_events.setdefault(kind, [])  # type: ignore[arg-type]
            self.t_events[kind].append(t)  # type: ignore[attr-defined]
        self.t_events = {k: np.asarray(v) for k, v in self.t_events.items()}

    def __getattr__(self, name: str) -> Any:
        arrays = self.__dict__.get("arrays", {})
        if name in arrays:
            return arrays[name]
        raise AttributeError(f"ValveResult has no {name!r}; arrays: {', '.join(arrays)}")

    def to_pandas(self) -> Any:
        """The trajectory as a pandas DataFrame (needs ``pip install pandas``)."""
        try:
            import pandas as pd
        except ImportError:
            raise ImportError("to_pandas needs pandas: pip install pandas") from None
        return pd.DataFrame(self.arrays)

    def plot(self, ax: Any = None) -> Any:
        """Plot Δp, p_m and p_w against time with matplotlib (needs ``pip install matplotlib``)."""
        try:
            import matplotlib.pyplot as plt
        except ImportError:
            raise ImportError("plot needs matplotlib: pip install matplotlib") from None
        if ax is None:
            _, ax = plt.subplots()
        for name in ("pm_mpa", "pw_mpa", "dp_mpa"):
            ax.plot(self.t, self.arrays[name], label=name)
        ax.set_xlabel("t (s)")
        ax.set_ylabel("pressure (MPa)")
        ax.legend()
        return ax


class HilResult(_Result):
    """A braking event: ``summary`` (the KPIs of ``pdl hil --summary json``) and ``stats``."""


def simulate_valve(params: Optional[Params] = None, *, dt_out_s: float = 1e-4) -> ValveResult:
    """Simulate the inlet valve and wheel cylinder of ``params`` (default: the paper's fig7
    case, 140 mA and an inlet ramp to 3.5 MPa), sampled every ``dt_out_s`` plus every event."""
    p = params if params is not None else Params()
    if not isinstance(p, Params):
        raise ParamError(f"params must be a pdl.Params, not {type(p).__name__}")
    return ValveResult(_pdl.simulate_valve(p._inner, float(dt_out_s)))


def simulate_hil(scenario: str = "mild", controller: str = "pdl", params: Optional[Params] = None) -> HilResult:
    """Simulate a braking event of the regenerative system from 80 km/h: ``scenario`` mild,
    medium or dynamic, ``controller`` pdl or pwm."""
    p = params if params is not None else Params()
    if not isinstance(p, Params):
        raise ParamError(f"params must be a pdl.Params, not {type(p).__name__}")
    return HilResult(_pdl.simulate_hil(p._inner, scenario, controller))
