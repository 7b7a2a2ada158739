"""Run a Monte Carlo study or a sweep on a Dask cluster, in chunks (pip install "dask[distributed]").

Each task runs one chunk of run indices ``[a, b)`` of the study with the engine's own threads;
run ``i`` draws from ChaCha8 stream ``i`` of the seed whichever worker runs it, so the gathered
table is identical, value for value, to a local :func:`pdl.monte_carlo` or :func:`pdl.sweep`.

On a real cluster, start a scheduler and workers on the machines (each with ``pdl`` installed,
the same version), then pass ``Client("tcp://scheduler:8786")``; ``threads_per_worker=1`` and
one worker per machine lets each task use all the cores of its machine (``n_jobs``). See
docs/python.md.
"""

from __future__ import annotations

from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from . import ParamError, Params, _axes_spec, _metric_list, _params_of, _pdl, _table, _tolerance_specs


def _chunk_mc(
    toml: str, specs: List[str], samples: int, seed: int, sampling: str, scenario: str,
    metrics: List[str], n_jobs: Optional[int], runs: Tuple[int, int],
) -> Dict[str, Any]:
    params = _pdl._Params.from_toml_str(toml)
    return dict(_pdl.monte_carlo(params, specs, samples, seed, sampling, scenario, metrics, n_jobs, runs))


def _chunk_sweep(
    toml: str, axes: List[Tuple[str, Optional[List[float]]]], scenario: str, metrics: List[str],
    n_jobs: Optional[int], runs: Tuple[int, int],
) -> Dict[str, Any]:
    params = _pdl._Params.from_toml_str(toml)
    return dict(_pdl.sweep(params, axes, scenario, metrics, n_jobs, runs))


def _gather(client: Any, futures: List[Any], shape: Dict[str, Any]) -> Dict[str, Any]:
    """Join the chunks' columns, in order; the study's shape (`_params`, ...) from `shape`."""
    parts: List[Dict[str, Any]] = client.gather(futures)
    out: Dict[str, Any] = {k: v for k, v in shape.items() if k.startswith("_")}
    for key in parts[0]:
        if key.startswith("_"):
            continue
        if key in ("status", "error"):
            out[key] = [v for p in parts for v in p[key]]
        else:
            out[key] = np.concatenate([p[key] for p in parts])
    return out


def _ranges(total: int, chunk: int) -> List[Tuple[int, int]]:
    if isinstance(chunk, bool) or not isinstance(chunk, int) or chunk < 1:
        raise ParamError(f"chunk = {chunk!r}: must be a whole number ≥ 1")
    return [(a, min(a + chunk, total)) for a in range(0, total, chunk)]


def monte_carlo(
    client: Any,
    tolerances: Union[Mapping[str, str], Sequence[str]],
    *,
    samples: int = 1000,
    seed: int = 1,
    sampling: str = "random",
    params: Optional[Params] = None,
    scenario: str = "valve",
    metrics: Union[None, str, Sequence[str]] = None,
    chunk: int = 10_000,
    n_jobs: Optional[int] = None,
) -> Any:
    """:func:`pdl.monte_carlo` on a Dask ``client``, one task per ``chunk`` runs."""
    specs = _tolerance_specs(tolerances, samples, seed)
    toml = _params_of(params).to_toml()
    ms = _metric_list(metrics)
    # Check the study on the client first: a bad tolerance is an error here, not on a worker.
    shape = _chunk_mc(toml, specs, samples, seed, sampling, scenario, ms, 1, (0, 0))
    futures = [
        client.submit(_chunk_mc, toml, specs, samples, seed, sampling, scenario, ms, n_jobs, r, pure=False)
        for r in _ranges(samples, chunk)
    ]
    return _table(_gather(client, futures, shape))


def sweep(
    client: Any,
    axes: Union[str, Mapping[str, Optional[Sequence[float]]]],
    *,
    params: Optional[Params] = None,
    scenario: str = "valve",
    metrics: Union[None, str, Sequence[str]] = None,
    chunk: int = 1000,
    n_jobs: Optional[int] = None,
) -> Any:
    """:func:`pdl.sweep` on a Dask ``client``, one task per ``chunk`` grid points."""
    spec = _axes_spec(axes)
    toml = _params_of(params).to_toml()
    ms = _metric_list(metrics)
    # Validates the study here and tells its size; runs nothing.
    shape = _chunk_sweep(toml, spec, scenario, ms, 1, (0, 0))
    futures = [
        client.submit(_chunk_sweep, toml, spec, scenario, ms, n_jobs, r, pure=False)
        for r in _ranges(int(shape["_runs"]), chunk)
    ]
    return _table(_gather(client, futures, shape))
