"""pdl: simulation of pressure-difference-limiting (PDL) brake valves and regenerative braking.

After Lv et al. (2014), Proc IMechE Part D 228(6):649-662. SI units inside; every output name
carries its unit (``dp_final_mpa``, ``t_s``).

>>> import pdl
>>> r = pdl.simulate_valve()
>>> round(r.summary["dp_final_mpa"], 2)
1.16
"""

from __future__ import annotations

import numbers
from typing import Any, Dict, Iterator, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from . import _pdl
from ._pdl import InternalError, ParamError, PdlError, SolverError

__version__: str = _pdl.__version__

__all__ = [
    "Params",
    "ValveResult",
    "BrakingResult",
    "HilResult",
    "simulate_valve",
    "simulate_braking",
    "simulate_hil",
    "keys",
    "sweep",
    "monte_carlo",
    "evaluate",
    "PdlError",
    "ParamError",
    "SolverError",
    "InternalError",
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
    """The full parameter tree with the defaults of docs/model.md (SI units, unit in every name).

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
        """Read a (possibly partial) TOML parameter file over the defaults: a regular file of
        at most 64 MiB (not a pipe or a device), read as the CLI reads ``--params``."""
        return cls._wrap(_pdl._Params.from_toml_file(str(path)))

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
    def doc(name: str) -> str:
        """What a parameter is: its meaning, unit, default and the default's source
        (``Params.doc("ks")``), as ``pdl params`` and docs/model.md §11 say."""
        return str(_pdl._Params.doc(name))

    @staticmethod
    def resolve(name: str) -> str:
        """The full dotted path a name or unique suffix stands for."""
        return str(_pdl._Params.resolve(name))

    def __getitem__(self, path: str) -> Any:
        """A number (SI) or, for a choice field such as ``"valve.magnet"``, its option's name."""
        if not isinstance(path, str):
            raise ParamError(f"{path!r}: parameter names are strings like 'valve.ks'")
        return self._inner.get(path)

    def __reduce__(self) -> Tuple[Any, Tuple[str]]:
        # Pickled as its TOML, which round-trips every value to the bit.
        return (Params.from_toml_str, (self._inner.to_toml(),))

    def __setitem__(self, path: str, value: Any) -> None:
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
    """What a run returns: ``summary``, every key of the CLI's ``--summary json`` with the same
    value (a count is an int, a flag a bool, a value that does not exist ``None``), and
    ``stats``, its solver keys (``steps``, ``rejected``, ..., ``events``). :func:`keys` says
    what each key means and its unit."""

    def __init__(self, raw: Dict[str, Any]) -> None:
        # A failed run's partial result (``SolverError.partial``) has no summary or stats.
        self.summary: Dict[str, Any] = dict(raw.get("summary", {}))
        self.stats: Dict[str, Any] = dict(raw.get("stats", {}))

    def __repr__(self) -> str:
        shown = [(k, v) for k, v in self.summary.items() if isinstance(v, float)][:3]
        keys = ", ".join(f"{k}={v:.6g}" for k, v in shown)
        return f"{type(self).__name__}({keys}, ...)"


class _Trace(_Result):
    """A result with a trajectory: ``t`` (s) and named arrays, also as attributes."""

    def __init__(self, raw: Dict[str, Any]) -> None:
        super().__init__(raw)
        self.arrays: Dict[str, Any] = dict(raw["arrays"])
        self.t: np.ndarray = self.arrays["t_s"]

    def __getattr__(self, name: str) -> Any:
        arrays = self.__dict__.get("arrays", {})
        if name in arrays:
            return arrays[name]
        raise AttributeError(f"{type(self).__name__} has no {name!r}; arrays: {', '.join(arrays)}")

    def to_pandas(self) -> Any:
        """The trajectory as a pandas DataFrame (needs ``pip install pandas``)."""
        try:
            import pandas as pd
        except ImportError:
            raise ImportError("to_pandas needs pandas: pip install pandas") from None
        return pd.DataFrame(self.arrays)


class ValveResult(_Trace):
    """A valve trajectory: ``t`` (s) and named arrays with the unit in the name (``x_mm``,
    ``pw_mpa``, ...), ``events`` (time and kind of every located event), ``summary``, ``stats``."""

    def __init__(self, raw: Dict[str, Any]) -> None:
        super().__init__(raw)
        self.events: List[Tuple[float, str]] = list(zip(raw["events_t_s"].tolist(), raw["events_kind"]))
        by_kind: Dict[str, List[float]] = {}
        for t, kind in self.events:
            by_kind.setdefault(kind, []).append(t)
        self.t_events: Dict[str, np.ndarray] = {k: np.asarray(v) for k, v in by_kind.items()}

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


class BrakingResult(_Trace):
    """A braking event at the ECU rate: ``t`` (s) and named arrays (``v_kmh``, ``pm_mpa``,
    ``pw_mpa``, ``p_regen_mpa``, ``p_equiv_mpa``, ``i_ma``, ...; the columns of ``pdl braking
    --out``), ``summary`` (the KPIs of ``pdl braking --summary json``) and ``stats``."""

    def plot(self) -> Any:
        """The paper's Figure 14-16 panels with matplotlib (needs ``pip install matplotlib``)."""
        try:
            import matplotlib.pyplot as plt
        except ImportError:
            raise ImportError("plot needs matplotlib: pip install matplotlib") from None
        fig, axes = plt.subplots(3, 2, figsize=(11, 9), sharex=True)
        a = self.arrays
        panels = [
            ("speed (km/h)", [("v", a["v_kmh"])]),
            ("pressure (MPa)", [("p_m", a["pm_mpa"]), ("p_equiv", a["p_equiv_mpa"])]),
            ("pressure (MPa)", [("p_m", a["pm_mpa"]), ("p_w", a["pw_mpa"])]),
            ("pressure (MPa)", [("p_regen", a["p_regen_mpa"])]),
            ("current (mA)", [("I", a["i_ma"])]),
        ]
        for ax, (label, series) in zip(axes.flat, panels):
            for name, y in series:
                ax.plot(self.t, y, label=name)
            ax.set_ylabel(label)
            ax.legend()
        axes.flat[-1].set_visible(False)
        for ax in axes[-1]:
            ax.set_xlabel("t (s)")
        return fig


def simulate_valve(
    params: Optional[Params] = None, *, dt_out_s: float = 1e-4, max_trace_bytes: Optional[int] = None
) -> ValveResult:
    """Simulate the inlet valve and wheel cylinder of ``params`` (default: the paper's fig7
    case, 140 mA and an inlet ramp to 3.5 MPa), sampled every ``dt_out_s`` plus every event.
    A grid whose trajectory would exceed ``max_trace_bytes`` (default 2 GiB) is refused before
    the run with :class:`ParamError`. Ctrl-C stops the run within about 20 ms.
    A run the solver cannot finish raises :class:`SolverError` with ``kind``, ``t_s`` and
    ``partial``, the trajectory up to ``t_s``."""
    p = params if params is not None else Params()
    if not isinstance(p, Params):
        raise ParamError(f"params must be a pdl.Params, not {type(p).__name__}")
    try:
        return ValveResult(_pdl.simulate_valve(p._inner, dt_out_s, max_trace_bytes))
    except SolverError as e:
        _wrap_partial(e, ValveResult)
        raise


def simulate_braking(
    scenario: str = "mild",
    controller: str = "pdl",
    params: Optional[Params] = None,
    *,
    max_trace_bytes: Optional[int] = None,
) -> BrakingResult:
    """Simulate a braking event of the regenerative system from 80 km/h: ``scenario`` mild,
    medium, dynamic or a pedal file ``NAME.csv`` (a header ``t_s,pm_mpa``, then rows),
    ``controller`` pdl or pwm. A run the solver cannot finish raises :class:`SolverError`
    with ``kind``, ``t_s`` and ``partial``, the trajectory up to ``t_s``."""
    p = params if params is not None else Params()
    if not isinstance(p, Params):
        raise ParamError(f"params must be a pdl.Params, not {type(p).__name__}")
    try:
        return BrakingResult(_pdl.simulate_braking(p._inner, scenario, controller, max_trace_bytes))
    except SolverError as e:
        _wrap_partial(e, BrakingResult)
        raise


#: The earlier names of :func:`simulate_braking` and :class:`BrakingResult` (``pdl hil``).
simulate_hil = simulate_braking
HilResult = BrakingResult


def keys(kind: str = "valve") -> List[Tuple[str, str, str]]:
    """Every summary key of a run kind (``"valve"`` or ``"braking"``) and every trajectory
    column (``"valve_columns"``, ``"braking_columns"``) as ``(name, unit, meaning)``: the
    vocabulary the CLI and these results share (docs/keys.md)."""
    return list(_pdl.vocabulary(kind))


def _wrap_partial(e: SolverError, result: Any) -> None:
    """Give a failed run's ``partial`` (the trajectory up to ``e.t_s``) the result's shape."""
    raw = getattr(e, "partial", None)
    if isinstance(raw, dict):
        setattr(e, "partial", result(raw))


def _table(columns: Dict[str, Any]) -> Any:
    """A study's table, columns in the CLI's order: a pandas DataFrame if pandas is installed,
    else the dict of NumPy arrays (``status`` and ``error`` as lists)."""
    lead = ["run", "stream"] if "stream" in columns else ["run"]
    order = [*lead, *columns["_params"], *columns["_metrics"], "status", "error"]
    cols: Dict[str, Any] = {k: columns[k] if k in ("status", "error") else np.asarray(columns[k]) for k in order}
    slopes = columns.get("_slopes")
    try:
        import pandas as pd
    except ImportError:
        if slopes is not None:
            cols["_slopes"] = dict(slopes)
        return cols
    df = pd.DataFrame(cols)
    if slopes is not None:
        df.attrs["slopes"] = dict(slopes)
    return df


def _real(name: str, x: Any) -> float:
    """``x`` as a float if it is a real number (int, float, NumPy scalar), never a bool, string
    or complex: the rule the compiled module applies to every number."""
    if isinstance(x, (bool, np.bool_)):
        raise ParamError(f"{name} = {x!r}: must be a number, not a bool")
    if not isinstance(x, numbers.Real):
        raise ParamError(f"{name} = {x!r}: must be a number (an int or a float), not {type(x).__name__}")
    return float(x)


def _axes_spec(axes: Union[str, Mapping[str, Optional[Sequence[float]]]]) -> List[Tuple[str, Optional[List[float]]]]:
    if isinstance(axes, str):
        axes = {axes: None}
    if not isinstance(axes, Mapping) or not axes:
        raise ParamError("axes must be a parameter name or a non-empty mapping of names to values")
    return [(str(k), None if v is None else [_real(str(k), x) for x in v]) for k, v in axes.items()]


def _tolerance_specs(tolerances: Union[Mapping[str, str], Sequence[str]], samples: Any, seed: Any) -> List[str]:
    """``"path=dist:tol"`` strings from a mapping or a list; `samples` and `seed` are checked
    by the compiled module (whole numbers, NumPy integers too; no bools; below 2^64)."""
    if isinstance(tolerances, Mapping):
        return [f"{k}={v}" for k, v in tolerances.items()]
    if isinstance(tolerances, str):
        return [tolerances]
    return [str(t) for t in tolerances]


def _params_of(params: Optional[Params]) -> Params:
    p = params if params is not None else Params()
    if not isinstance(p, Params):
        raise ParamError(f"params must be a pdl.Params, not {type(p).__name__}")
    return p


def _metric_list(metrics: Union[None, str, Sequence[str]]) -> List[str]:
    if metrics is None:
        return []
    if isinstance(metrics, str):
        return [metrics]
    return [str(m) for m in metrics]


def sweep(
    axes: Union[str, Mapping[str, Optional[Sequence[float]]]],
    *,
    params: Optional[Params] = None,
    scenario: str = "valve",
    metrics: Union[None, str, Sequence[str]] = None,
    n_jobs: Optional[int] = None,
) -> Any:
    """Sweep parameters over a full grid, as ``pdl sweep`` does, with the same results.

    ``axes`` is a parameter name (±20 % about its nominal value in 11 points) or a mapping
    from names to values (SI; ``None`` for the ±20 % default), the last varying fastest.
    Returns a tidy table: one row per run with ``run``, the parameters, the KPIs, ``status``
    and ``error`` (a pandas DataFrame if pandas is installed, else a dict of NumPy arrays).
    A one-parameter sweep also gives the least-squares slope of each KPI where a slope means
    something (as ``pdl sweep`` prints them): ``df.attrs["slopes"]``, or ``table["_slopes"]``
    without pandas.
    """
    cols = _pdl.sweep(_params_of(params)._inner, _axes_spec(axes), scenario, _metric_list(metrics), n_jobs)
    return _table(cols)


def monte_carlo(
    tolerances: Union[Mapping[str, str], Sequence[str]],
    *,
    samples: int = 1000,
    seed: int = 1,
    sampling: str = "random",
    params: Optional[Params] = None,
    scenario: str = "valve",
    metrics: Union[None, str, Sequence[str]] = None,
    n_jobs: Optional[int] = None,
) -> Any:
    """A Monte Carlo tolerance study, as ``pdl mc`` runs it, bit for bit the same.

    ``tolerances`` maps parameter names to tolerances (``{"valve.ks": "norm:10%",
    "valve.x0": "unif:±0.05mm"}``) or lists ``"path=dist:tol"`` strings; ±tol is 3σ for
    ``norm``. Run ``i`` draws from ChaCha8 stream ``i`` of ``seed``, so the result does not
    depend on ``n_jobs``. Returns a tidy table as :func:`sweep` does, with ``stream``.
    """
    specs = _tolerance_specs(tolerances, samples, seed)
    cols = _pdl.monte_carlo(
        _params_of(params)._inner, specs, samples, seed, sampling, scenario, _metric_list(metrics), n_jobs
    )
    return _table(cols)


def evaluate(
    X: Any,
    names: Sequence[str],
    scenario: str = "valve",
    metric: Union[None, str, Sequence[str]] = None,
    *,
    params: Optional[Params] = None,
    n_jobs: Optional[int] = None,
    on_error: str = "raise",
) -> np.ndarray:
    """Evaluate KPIs at many parameter points at once, in parallel: ``f(X) -> Y``.

    ``X`` is (N, D), column ``j`` the values (SI) of parameter ``names[j]``. With ``metric`` a
    name the result is (N,); with a list, (N, k); by default the scenario's first KPI. So
    SALib's ``ProblemSpec(...).evaluate(lambda X: pdl.evaluate(X, names))`` works directly.
    A run that fails raises its error (``on_error="raise"``) or gives NaN (``"nan"``).
    """
    if on_error not in ("raise", "nan"):
        raise ParamError(f"on_error = {on_error!r}: must be 'raise' or 'nan'")
    if isinstance(X, np.ma.MaskedArray) and np.ma.is_masked(X):
        raise ParamError("X is a masked array with masked values; fill or drop them first (X.filled(...) or X.compressed())")
    try:
        raw = np.asarray(X)
    except (TypeError, ValueError):
        raise ParamError("X must be a 2-D array of numbers, shape (N, D)") from None
    if raw.dtype.kind not in "iuf":
        what = {"c": "complex", "b": "bool", "U": "string", "S": "bytes", "O": "object"}.get(raw.dtype.kind, str(raw.dtype))
        raise ParamError(f"X must be an array of numbers (ints or floats); it has {what} values (dtype {raw.dtype})")
    x = np.ascontiguousarray(raw, dtype=np.float64)
    if x.ndim != 2:
        raise ParamError(f"X has shape {x.shape}; it must be 2-D, (N, D) with D = len(names) = {len(names)}")
    if isinstance(names, str):
        names = [names]
    single = isinstance(metric, str) or metric is None
    metrics = _metric_list(metric)
    y, errors = _pdl.evaluate(_params_of(params)._inner, x, [str(n) for n in names], scenario, metrics, n_jobs)
    failed = [(i, e) for i, e in enumerate(errors) if e is not None]
    if failed and on_error == "raise":
        i, e = failed[0]
        raise SolverError(f"row {i} of X ({len(failed)} rows failed): {e}")
    if single:
        return np.asarray(y[:, 0])
    return np.asarray(y)
