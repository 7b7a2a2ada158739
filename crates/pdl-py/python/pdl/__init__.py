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
import os
from typing import Any, Dict, Iterator, List, Mapping, Optional, Sequence, Tuple, Union, cast

import numpy as np

from . import _pdl
from ._pdl import HilError, InternalError, ParamError, PdlError, SolverError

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
    "plot_study",
    "sweep",
    "monte_carlo",
    "evaluate",
    "fit_static",
    "fit",
    "FitResult",
    "read_trace",
    "residuals",
    "jacobian",
    "compare",
    "Comparison",
    "simd",
    "PdlError",
    "ParamError",
    "SolverError",
    "HilError",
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

    def plot(self) -> Any:
        """The run as two titled panels with units: the pressures (p_m, p_w and Δp with the
        static law of eq 12) and the core's position; returns the matplotlib figure (needs
        ``pip install matplotlib``)."""
        plt = _pyplot()
        fig, (top, bottom) = plt.subplots(2, 1, figsize=(9, 7), sharex=True)
        a = self.arrays
        top.plot(self.t, a["pm_mpa"], label="p_m, inlet")
        top.plot(self.t, a["pw_mpa"], label="p_w, wheel cylinder")
        top.plot(self.t, a["dp_mpa"], label="Δp = p_m − p_w")
        law = self.summary.get("dp_lim_static_mpa")
        if law is not None:
            top.axhline(law, color="grey", linestyle="--", label=f"static law {law:.3f} MPa")
        top.set_title("Pressures")
        top.set_ylabel("pressure (MPa)")
        top.legend()
        bottom.plot(self.t, a["x_mm"], color="C3")
        bottom.set_title("Core position (0 on the seat)")
        bottom.set_ylabel("x (mm)")
        bottom.set_xlabel("time (s)")
        s = self.summary
        fig.suptitle(
            f"Valve at {s.get('current_ma', float('nan')):.0f} mA, inlet to {s.get('pm_plateau_mpa', float('nan')):.2f} MPa: "
            f"Δp {s.get('dp_final_mpa', float('nan')):.3f} MPa, {s.get('openings', '?')} openings"
        )
        fig.tight_layout()
        return fig


def _pyplot() -> Any:
    try:
        import matplotlib.pyplot as plt
    except ImportError:
        raise ImportError("plot needs matplotlib: pip install matplotlib") from None
    return plt


class BrakingResult(_Trace):
    """A braking event at the ECU rate: ``t`` (s) and named arrays (``v_kmh``, ``pm_mpa``,
    ``pw_mpa``, ``p_regen_mpa``, ``p_equiv_mpa``, ``i_ma``, ...; the columns of ``pdl braking
    --out``), ``summary`` (the KPIs of ``pdl braking --summary json``) and ``stats``."""

    def plot(self) -> Any:
        """The paper's Figure 14-16 panels, as ``pdl braking --plot`` draws them: titled, with
        units, a legend where a panel has more than one curve; returns the matplotlib figure
        (needs ``pip install matplotlib``)."""
        plt = _pyplot()
        fig, axes = plt.subplots(3, 2, figsize=(12, 10), sharex=True)
        a = self.arrays
        panels = [
            ("Vehicle speed", "speed (km/h)", [("v", a["v_kmh"])]),
            ("Driver demand and equivalent pressure", "pressure (MPa)",
             [("p_m (demand)", a["pm_mpa"]), ("p_equiv = p_regen + p_w", a["p_equiv_mpa"])]),
            ("Master and wheel cylinder", "pressure (MPa)", [("p_m", a["pm_mpa"]), ("p_w", a["pw_mpa"])]),
            ("Regenerative braking, equivalent pressure", "pressure (MPa)", [("p_regen", a["p_regen_mpa"])]),
            ("Inlet coil current", "current (mA)", [("I_cmd (command)", a["i_cmd_ma"]), ("I", a["i_ma"])]),
            ("Inlet coil temperature", "temperature (°C)", [("T_coil", a["t_coil_c"])]),
        ]
        for ax, (title, label, series) in zip(axes.flat, panels):
            for name, y in series:
                ax.plot(self.t, y, label=name)
            ax.set_title(title)
            ax.set_ylabel(label)
            if len(series) > 1:
                ax.legend()
        for ax in axes[-1]:
            ax.set_xlabel("time (s)")
        s = self.summary
        fig.suptitle(
            f"{s.get('scenario', '')} braking, {str(s.get('controller', '')).upper()}: RMSE "
            f"{s.get('rmse_mpa', float('nan')):.2e} MPa, mean deceleration {s.get('mean_decel_mps2') or float('nan'):.2f} m/s²"
        )
        fig.tight_layout()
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


def simd() -> Dict[str, Any]:
    """How this process runs a valve study's runs side by side in SIMD lanes on this CPU:
    ``isa`` (the vector unit used: ``"avx2"``, ``"sse2"``, ``"avx512"``), ``lanes`` (runs at
    once), ``detected_isa`` (the CPU's widest unit this build can use), ``avx512_built`` and a
    one-line ``description`` (the ``simd:`` line of ``pdl --version``). Results never depend
    on it, only the speed does (docs/model.md §13)."""
    return dict(_pdl.simd())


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


def _whole(name: str, x: Any) -> int:
    """``x`` as an int if it is a whole number ≥ 0 below 2^64 (int, NumPy integer), never a bool
    or a float."""
    if isinstance(x, (bool, np.bool_)) or not isinstance(x, numbers.Integral):
        raise ParamError(f"{name} = {x!r}: must be a whole number")
    if not 0 <= int(x) < 2**64:
        raise ParamError(f"{name} = {x!r}: must be ≥ 0 and below 2^64")
    return int(x)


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


def plot_study(table: Any, spec: Optional[Tuple[str, float, float]] = None) -> Any:
    """A study's table as ``pdl sweep|mc --plot`` draws it: a one-parameter sweep as each KPI
    against the parameter (the simulated Δp beside the static law), a two-parameter one as a
    heat map per KPI, a Monte Carlo study (its table has ``stream``) as a histogram per KPI with
    P5 / P50 / P95 and, if given, the spec ``(kpi, low, high)`` and its yield. Returns the
    matplotlib figure (needs ``pip install matplotlib``)."""
    keys = table.columns if hasattr(table, "columns") else table if isinstance(table, Mapping) else None
    if keys is None or "run" not in keys or "status" not in keys:
        raise ParamError("plot_study draws the table pdl.sweep or pdl.monte_carlo returned (with run and status columns)")
    if spec is not None and (len(spec) != 3 or not isinstance(spec[0], str)):
        raise ParamError(f"spec = {spec!r}: must be (kpi, low, high), e.g. ('dp_final_mpa', 1.05, 1.3)")
    plt = _pyplot()
    cols = {k: np.asarray(table[k]) for k in keys if not str(k).startswith("_")}
    names = [k for k in cols if k not in ("run", "stream", "status", "error")]
    params = [k for k in names if "." in k]
    kpis = [k for k in names if "." not in k]
    monte_carlo = "stream" in cols
    if not monte_carlo and len(params) == 1 and "dp_final_mpa" in kpis and "dp_lim_static_mpa" in kpis:
        kpis.remove("dp_lim_static_mpa")
    n = len(kpis)
    rows = (n + 1) // 2
    fig, axes = plt.subplots(rows, 2, figsize=(12, 4 * rows), squeeze=False)
    for ax, kpi in zip(axes.flat, kpis):
        y = cols[kpi].astype(float)
        if monte_carlo:
            finite = y[np.isfinite(y)]
            ax.hist(finite, bins=int(np.clip(round(np.sqrt(len(finite))), 10, 60)), color="C0", alpha=0.7,
                    label=f"{len(finite)} runs")
            for q in (5, 50, 95):
                v = float(np.percentile(finite, q)) if len(finite) else float("nan")
                ax.axvline(v, color="C1", label=f"P{q} {v:.4g}")
            if spec is not None and spec[0] == kpi:
                for v, side in ((spec[1], "spec low"), (spec[2], "spec high")):
                    ax.axvline(v, color="C3", label=f"{side} {v:g}")
            ax.set_xlabel(kpi)
            ax.set_ylabel("runs")
            ax.legend()
        elif len(params) == 1:
            x = cols[params[0]]
            ax.plot(x, y, "o-", label=kpi)
            if kpi == "dp_final_mpa" and "dp_lim_static_mpa" in cols:
                ax.plot(x, cols["dp_lim_static_mpa"], "o-", color="C3", label="static law, eq 12")
                ax.legend()
            ax.set_xlabel(f"{params[0]} ({dict(Params.paths()).get(params[0], '')})")
            ax.set_ylabel(kpi)
        elif len(params) == 2:
            xs, ys = np.unique(cols[params[1]]), np.unique(cols[params[0]])
            z = y.reshape(len(ys), len(xs))
            im = ax.pcolormesh(xs, ys, z, shading="nearest", cmap="coolwarm")
            fig.colorbar(im, ax=ax, label=kpi)
            ax.set_xlabel(params[1])
            ax.set_ylabel(params[0])
        else:
            raise ParamError("plot_study draws a sweep of one or two parameters, or a Monte Carlo study")
        ax.set_title(kpi)
    for ax in list(axes.flat)[n:]:
        ax.set_visible(False)
    title = ("Monte Carlo" if monte_carlo else "Sweep of " + " × ".join(params)) + f", {len(cols['run'])} runs"
    if monte_carlo and spec is not None and spec[0] in cols:
        judged = cols[spec[0]].astype(float)
        inside = float(np.mean((judged >= spec[1]) & (judged <= spec[2])))
        title += f"; yield {spec[0]} in [{spec[1]:g}, {spec[2]:g}]: {100.0 * inside:.2f} %"
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def fit_static(i_ma: Sequence[float], dp_mpa: Sequence[float], *, params: Optional[Params] = None) -> Dict[str, Any]:
    """End-of-line calibration, as ``pdl fit --static`` does it (docs/model.md §10.5).

    ``i_ma`` (mA) and ``dp_mpa`` (MPa) are the measured static curve, in the order measured
    (rising and falling sweeps allowed). Returns ``ki_n_per_a``, ``x0_m`` and their standard
    errors (``*_se_*``), the line (``slope_mpa_per_a``, ``intercept_mpa``), ``r2``,
    ``residual_rms_mpa``, ``residuals_mpa``, ``hysteresis_mpa`` (rising less falling, or None)
    and ``ecu_toml``, the calibration as a parameter file (``Params.from_toml_str``). The ECU's
    geometry is ``params``' (``ecu.rv``, ``ecu.phi_deg``, ``ecu.ks``, ``ecu.xm``).
    """
    try:
        i = [float(v) for v in i_ma]
        dp = [float(v) for v in dp_mpa]
    except (TypeError, ValueError) as e:
        raise ParamError(f"i_ma and dp_mpa must be sequences of numbers ({e})") from None
    return _pdl.fit_static(_params_of(params)._inner, i, dp)


_TRACE_COLUMNS = ("t_s", "pm_mpa", "i_ma", "pw_mpa")

TraceLike = Union[str, "os.PathLike[str]", Mapping[str, Any], Any]


def read_trace(path: Union[str, "os.PathLike[str]"]) -> Dict[str, Any]:
    """A measured trace file, read and checked as ``pdl fit --traces`` reads it.

    The CSV holds ``t_s,pm_mpa,i_ma,pw_mpa`` (other columns are ignored, so ``pdl valve --out``
    files do). Returns ``{"name", "t_s", "pm_mpa", "i_ma", "pw_mpa"}`` with NumPy arrays; read a
    file once and pass the dict to :func:`residuals` in a loop.
    """
    name, t, pm, i, pw = _pdl.read_trace(os.fspath(path))
    return {"name": name, "t_s": np.asarray(t), "pm_mpa": np.asarray(pm), "i_ma": np.asarray(i), "pw_mpa": np.asarray(pw)}


def _trace_items(traces: Union[TraceLike, Sequence[TraceLike]]) -> List[Any]:
    """Traces as the engine takes them: a path stays a path; a mapping, DataFrame or
    :class:`ValveResult` with the four columns becomes ``(name, t_s, pm_mpa, i_ma, pw_mpa)``."""
    one = isinstance(traces, (str, os.PathLike, _Trace)) or hasattr(traces, "keys") or hasattr(traces, "columns")
    # A trace's own type is open (a DataFrame is one), so each item is Any.
    seq: Sequence[Any] = [traces] if one else cast(Sequence[Any], traces)
    items: List[Any] = []
    for k, tr in enumerate(seq):
        if isinstance(tr, (str, os.PathLike)):
            items.append(os.fspath(tr))
            continue
        if isinstance(tr, _Trace):
            tr = tr.arrays
        try:
            cols = [np.asarray(tr[c], dtype=np.float64).ravel().tolist() for c in _TRACE_COLUMNS]
        except (KeyError, IndexError, TypeError, ValueError) as e:
            raise ParamError(
                f"traces[{k}]: must be a CSV path or a mapping / DataFrame with columns "
                f"{', '.join(_TRACE_COLUMNS)} ({type(e).__name__}: {e})"
            ) from None
        name = str(tr["name"]) if hasattr(tr, "keys") and "name" in tr.keys() and not hasattr(tr, "columns") else f"trace {k}"
        items.append((name, *cols))
    if not items:
        raise ParamError("traces: give at least one measured trace")
    return items


def _names_list(names: Union[str, Sequence[str]]) -> List[str]:
    return [names] if isinstance(names, str) else [str(n) for n in names]


def residuals(
    x: Any,
    names: Union[str, Sequence[str]],
    traces: Union[TraceLike, Sequence[TraceLike]],
    *,
    params: Optional[Params] = None,
    n_jobs: Optional[int] = None,
) -> np.ndarray:
    """The valve's misfit to measured traces: ``p_w,sim − p_w,measured`` (MPa) at every sample
    of every trace in turn (docs/model.md §10.7), with ``names`` (SI values ``x``) set over
    ``params``.

    ``x`` of shape (D,) gives (M,); of shape (K, D) gives (K, M), the K·traces runs in parallel
    on the batch engine's ``n_jobs`` threads. So ``scipy.optimize.least_squares(lambda x:
    pdl.residuals(x, names, traces), x0, jac=lambda x: pdl.jacobian(x, names, traces))`` fits
    with pdl's parallel map. A value the valve refuses raises ParamError (give least_squares
    its bounds), a point it cannot run at SolverError.
    """
    names = _names_list(names)
    arr = np.asarray(x, dtype=np.float64)
    single = arr.ndim == 1
    rows = np.atleast_2d(arr)
    if rows.ndim != 2 or rows.shape[1] != len(names):
        raise ParamError(f"x has shape {arr.shape}; it must be (D,) or (K, D) with D = len(names) = {len(names)}")
    if not np.all(np.isfinite(rows)):
        raise ParamError("x holds a value that is not finite")
    y, errors = _pdl.residuals(_params_of(params)._inner, rows.tolist(), names, _trace_items(traces), n_jobs)
    failed = [(i, e) for i, e in enumerate(errors) if e is not None]
    if failed:
        i, (kind, message) = failed[0]
        error = ParamError if kind == "invalid_parameters" else SolverError
        raise error(f"row {i} of x ({len(failed)} rows failed): {message}")
    return np.asarray(y[0]) if single else np.asarray(y)


def jacobian(
    x: Any,
    names: Union[str, Sequence[str]],
    traces: Union[TraceLike, Sequence[TraceLike]],
    *,
    rel_step: float = 1e-3,
    params: Optional[Params] = None,
    n_jobs: Optional[int] = None,
) -> np.ndarray:
    """The (M, D) Jacobian of :func:`residuals` at ``x`` (MPa per SI unit) by central
    differences of ``rel_step`` times each value (times 1 where it is 0), the 2·D points run at
    once on the batch engine: what ``least_squares(..., jac=...)`` takes. Central, not forward:
    a hybrid valve's trajectory has kinks (docs/model.md §10.7)."""
    x0 = np.asarray(x, dtype=np.float64)
    if x0.ndim != 1:
        raise ParamError(f"x has shape {x0.shape}; it must be (D,)")
    if not (0.0 < rel_step <= 0.1):
        raise ParamError(f"rel_step = {rel_step!r}: must be in (0, 0.1]")
    h = rel_step * np.where(x0 != 0.0, np.abs(x0), 1.0)
    points = np.concatenate([x0 + np.diag(h), x0 - np.diag(h)])
    r = residuals(points, names, traces, params=params, n_jobs=n_jobs)
    d = len(x0)
    return np.asarray(((r[:d] - r[d:]) / (2.0 * h[:, None])).T)


class FitResult:
    """A dynamic fit, as ``pdl fit --traces`` reports it (docs/model.md §10.7).

    ``estimates`` / ``se``: dicts by parameter path (SI); ``table``: one row per parameter
    (``parameter``, ``estimate``, ``se``, ``start``, ``unit``, ``at_bound``), a DataFrame if
    pandas is installed; ``correlation``: (D, D) array; ``residual_rms_mpa``; ``traces``: per
    trace ``name``, ``rows``, ``residual_rms_mpa`` and ``fitted_pw_mpa``; ``converged`` and
    ``termination``; ``starts`` (each start's start, estimate, cost, termination, evaluations,
    iterations) and ``best``; ``runs`` (valve runs in all); ``params_toml``, the fitted values
    as a parameter file, and ``params``, a :class:`Params` with them applied."""

    def __init__(self, raw: Dict[str, Any], base: Params) -> None:
        rows: List[Dict[str, Any]] = list(raw["params"])
        self.rows = rows
        self.estimates: Dict[str, float] = {r["parameter"]: float(r["estimate"]) for r in rows}
        self.se: Dict[str, float] = {r["parameter"]: float(r["se"]) for r in rows}
        try:
            import pandas as pd
        except ImportError:
            self.table: Any = rows
        else:
            self.table = pd.DataFrame(rows)
        self.correlation = np.asarray(raw["correlation"], dtype=np.float64)
        self.residual_rms_mpa: float = float(raw["residual_rms_mpa"])
        self.traces: List[Dict[str, Any]] = [
            {**t, "fitted_pw_mpa": np.asarray(t["fitted_pw_mpa"])} for t in raw["traces"]
        ]
        self.converged: bool = bool(raw["converged"])
        self.termination: str = str(raw["termination"])
        self.starts: List[Dict[str, Any]] = list(raw["starts"])
        self.best: int = int(raw["best"])
        self.runs: int = int(raw["runs"])
        self.iterations: int = int(self.starts[self.best]["iterations"])
        self.loss: str = str(raw["loss"])
        self.params_toml: str = str(raw["params_toml"])
        fitted = base.copy()
        for path, value in self.estimates.items():
            fitted[path] = value
        self.params = fitted

    def __repr__(self) -> str:
        body = ", ".join(f"{p} = {v:.6g} ± {self.se[p]:.2g}" for p, v in self.estimates.items())
        state = "converged" if self.converged else f"not converged: {self.termination}"
        return f"FitResult({body}; residual RMS {self.residual_rms_mpa * 1e3:.3g} kPa, {state})"


def _bound_specs(bounds: Optional[Mapping[str, Tuple[Optional[float], Optional[float]]]]) -> List[str]:
    if bounds is None:
        return []
    specs = []
    for name, pair in bounds.items():
        try:
            lo, hi = pair
        except (TypeError, ValueError):
            raise ParamError(f"bounds[{name!r}] = {pair!r}: must be a pair (lo, hi), either None") from None
        lo_s, hi_s = ("" if v is None else repr(_real(f"bounds[{name!r}]", v)) for v in (lo, hi))
        specs.append(f"{name}={lo_s}:{hi_s}")
    return specs


def _opt_real(name: str, x: Any) -> Optional[float]:
    return None if x is None else _real(name, x)


def _opt_whole(name: str, x: Any) -> Optional[int]:
    return None if x is None else _whole(name, x)


def _opt_str(x: Any) -> Optional[str]:
    return None if x is None else str(x)


def fit(
    traces: Union[TraceLike, Sequence[TraceLike]],
    params: Union[str, Sequence[str]],
    *,
    bounds: Optional[Mapping[str, Tuple[Optional[float], Optional[float]]]] = None,
    loss: Optional[str] = None,
    f_scale_mpa: Optional[float] = None,
    starts: Optional[int] = None,
    tolerances: Union[None, Mapping[str, str], Sequence[str]] = None,
    seed: Optional[int] = None,
    sampling: Optional[str] = None,
    jacobian: Optional[str] = None,
    diff_step: Optional[float] = None,
    tol: Optional[float] = None,
    max_evaluations: Optional[int] = None,
    base: Optional[Params] = None,
    n_jobs: Optional[int] = None,
) -> FitResult:
    """Fit plant parameters to measured wheel-pressure traces, as ``pdl fit --traces`` does
    (docs/model.md §10.7), with the same result.

    ``traces``: CSV paths, or mappings / DataFrames / :class:`ValveResult` with ``t_s, pm_mpa,
    i_ma, pw_mpa``; ``params``: the paths to fit (``["valve.ki", "valve.x0",
    "valve.damping_length"]``), started from their values in ``base`` (default parameters if
    None). ``bounds``: ``{path: (lo, hi)}`` in SI, either side None. ``loss``: linear, soft_l1,
    huber or cauchy, at scale ``f_scale_mpa``. ``starts`` > 1 draws further starts from
    ``tolerances`` (as :func:`monte_carlo` takes them) or uniformly between both bounds, and
    keeps the best. An option left None is ``pdl fit``'s default (``pdl fit --help``: loss
    linear, f_scale 0.01 MPa, 1 start, seed 1, random sampling, central differences of 1e-3,
    tol 1e-8, 200 evaluations). Returns a :class:`FitResult`; ``converged`` False is a result
    (the best estimate), not an error. Ctrl-C stops it with KeyboardInterrupt.
    """
    base_params = _params_of(base)
    names = _names_list(params)
    n_starts = None if starts is None else _whole("starts", starts)
    specs = [] if tolerances is None else _tolerance_specs(tolerances, n_starts, seed)
    raw = _pdl.fit(
        base_params._inner,
        _trace_items(traces),
        names,
        _bound_specs(bounds),
        specs,
        _opt_str(loss),
        _opt_real("f_scale_mpa", f_scale_mpa),
        n_starts,
        _opt_whole("seed", seed),
        _opt_str(sampling),
        _opt_str(jacobian),
        _opt_real("diff_step", diff_step),
        _opt_real("tol", tol),
        _opt_whole("max_evaluations", max_evaluations),
        n_jobs,
    )
    return FitResult(raw, base_params)


class Comparison:
    """Table 3, as ``pdl compare [--tolerances]`` computes it (docs/model.md §10.6).

    ``table``: one row per scenario, controller (``pwm``, ``pdl``) and ECU (``nominal``, or
    ``end-of-line``: calibrated on the unit's own static sweep), with the nominal unit's
    ``rmse_mpa_nominal`` and ``mean_decel_mps2_nominal``, their ``_p5`` / ``_p50`` / ``_p95``
    over the units (NaN without tolerances), ``units`` counted, and the paper's Table 3 for the
    nominal ECU (``paper_rmse_mpa``, ``paper_mean_decel_mps2``). A pandas DataFrame if pandas is
    installed, else a list of dicts. ``units``: every unit's KPIs, as :func:`monte_carlo` gives
    them (``None`` without tolerances)."""

    def __init__(self, raw: Dict[str, Any]) -> None:
        rows: List[Dict[str, Any]] = list(raw["rows"])
        self.rows = rows
        try:
            import pandas as pd
        except ImportError:
            self.table: Any = rows
        else:
            self.table = pd.DataFrame(rows)
        units = raw.get("units")
        self.units: Any = None if units is None else _table(units)

    def __repr__(self) -> str:
        n = max((int(r["units"]) for r in self.rows), default=0)
        return f"Comparison({len(self.rows)} rows, {n} units)"


def compare(
    tolerances: Union[None, Mapping[str, str], Sequence[str]] = None,
    *,
    samples: int = 200,
    seed: int = 1,
    sampling: str = "random",
    params: Optional[Params] = None,
    n_jobs: Optional[int] = None,
) -> Comparison:
    """PDL against PWM in the three braking scenarios, as ``pdl compare`` does, bit for bit.

    Without ``tolerances``: the nominal unit (Table 3), with the ECU nominal and end-of-line
    calibrated. With them (as :func:`monte_carlo` takes them): also ``samples`` units drawn
    from the tolerances (the plant only; the ECU keeps its calibration), each braked by both
    controllers with the nominal ECU and with its own end-of-line calibration, and the
    distribution of each KPI (P5 / P50 / P95). Runs on ``n_jobs`` threads; the result does not
    depend on it. Returns a :class:`Comparison`.
    """
    specs = [] if tolerances is None else _tolerance_specs(tolerances, samples, seed)
    raw = _pdl.compare(_params_of(params)._inner, specs, samples, seed, sampling, n_jobs)
    return Comparison(raw)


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
