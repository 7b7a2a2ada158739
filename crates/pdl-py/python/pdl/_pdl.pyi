"""Type stubs of the compiled module `pdl._pdl` (checked by `mypy.stubtest` in the test command)."""

from typing import Any, Dict, List, Optional, Tuple, final

__version__: str
__all__ = [
    "InternalError",
    "ParamError",
    "PdlError",
    "SolverError",
    "_Params",
    "_panic_for_tests",
    "__version__",
    "evaluate",
    "monte_carlo",
    "simulate_braking",
    "simulate_valve",
    "sweep",
    "vocabulary",
    "fit_static",
    "fit",
    "residuals",
    "read_trace",
    "compare",
    "HilError",
    "HilLink",
    "HilController",
    "hil_dbc",
    "simd",
]

class PdlError(Exception): ...
class ParamError(PdlError): ...
class SolverError(PdlError): ...
class InternalError(PdlError): ...
class HilError(PdlError): ...

@final
class HilLink:
    def __new__(cls, address: str) -> "HilLink": ...
    def next(self, timeout_s: float = 30.0) -> Optional[Tuple[int, Dict[str, float]]]: ...
    def send(self, seq: int, t_s: float, command: Dict[str, Any]) -> None: ...

@final
class HilController:
    def __new__(cls, params: _Params, controller: str) -> "HilController": ...
    def step(self, seq: int, sensors: Dict[str, float]) -> Dict[str, Any]: ...

def hil_dbc() -> str: ...

def _panic_for_tests() -> None: ...

@final
class _Params:
    def __new__(cls) -> _Params: ...
    @staticmethod
    def from_toml_str(text: str, source_name: str = "<string>") -> _Params: ...
    @staticmethod
    def from_toml_file(path: str) -> _Params: ...
    def to_toml(self) -> str: ...
    def get(self, path: str) -> Any: ...
    def set(self, path: str, value: Any) -> None: ...
    def update(self, values: Dict[str, Any]) -> None: ...
    def validate(self) -> None: ...
    @staticmethod
    def resolve(path: str) -> str: ...
    @staticmethod
    def doc(path: str) -> str: ...
    @staticmethod
    def paths() -> List[Tuple[str, str]]: ...
    def __eq__(self, value: object, /) -> bool: ...

def simulate_valve(params: _Params, dt_out_s: Any = None, max_trace_bytes: Any = None) -> Dict[str, Any]: ...
def vocabulary(kind: str) -> List[Tuple[str, str, str]]: ...
def simulate_braking(
    params: _Params, scenario: str = "mild", controller: str = "pdl", max_trace_bytes: Any = None
) -> Dict[str, Any]: ...
def sweep(
    params: _Params,
    axes: List[Tuple[str, Optional[List[float]]]],
    scenario: str = "valve",
    metrics: List[str] = ...,
    n_jobs: Any = None,
    runs: Optional[Tuple[int, int]] = None,
) -> Dict[str, Any]: ...
def monte_carlo(
    params: _Params,
    tolerances: List[str],
    samples: Any = None,
    seed: Any = None,
    sampling: str = "random",
    scenario: str = "valve",
    metrics: List[str] = ...,
    n_jobs: Any = None,
    runs: Optional[Tuple[int, int]] = None,
) -> Dict[str, Any]: ...
def fit_static(params: _Params, i_ma: List[float], dp_mpa: List[float]) -> Dict[str, Any]: ...
def read_trace(path: Any) -> Tuple[str, List[float], List[float], List[float], List[float]]: ...
def residuals(
    params: _Params,
    x: List[List[float]],
    names: List[str],
    traces: List[Any],
    n_jobs: Any = None,
) -> Tuple[Any, List[Optional[Tuple[str, str]]]]: ...
def fit(
    params: _Params,
    traces: List[Any],
    names: List[str],
    bounds: List[str],
    tolerances: List[str],
    loss: Optional[str] = None,
    f_scale_mpa: Optional[float] = None,
    starts: Optional[int] = None,
    seed: Optional[int] = None,
    sampling: Optional[str] = None,
    jacobian: Optional[str] = None,
    diff_step: Optional[float] = None,
    tol: Optional[float] = None,
    max_evaluations: Optional[int] = None,
    n_jobs: Any = None,
) -> Dict[str, Any]: ...
def compare(
    params: _Params,
    tolerances: List[str],
    samples: Any = None,
    seed: Any = None,
    sampling: str = "random",
    n_jobs: Any = None,
) -> Dict[str, Any]: ...
def evaluate(
    params: _Params,
    x: Any,
    names: List[str],
    scenario: str = "valve",
    metrics: List[str] = ...,
    n_jobs: Any = None,
) -> Tuple[Any, List[Optional[str]]]: ...

def simd() -> Dict[str, Any]: ...
