"""Issue 14 through the Python API: signals, bounded resources, picklable errors and
parameters, snapshots across threads, and strict number types (docs/reliability.md)."""

import multiprocessing
import os
import pickle
import signal
import threading
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest

import pdl


def _slow_params(t_end_s: float = 2.5) -> pdl.Params:
    """A valve run of about 4 s of wall time per simulated second (steps of at most 0.1 µs)."""
    p = pdl.Params()
    p["solver.h_max_s"] = 1e-7
    p["solver.h_min_s"] = 1e-12
    p["solver.max_steps"] = 1_000_000_000
    p["inputs.t_end_s"] = t_end_s
    return p


def _interrupt_after(seconds: float) -> threading.Timer:
    timer = threading.Timer(seconds, lambda: os.kill(os.getpid(), signal.SIGINT))
    timer.start()
    return timer


# --- item 1 and the 0.5 s requirement: Ctrl-C on a single run --------------------------------


@pytest.mark.parametrize("which", ["valve", "hil"])
def test_ctrl_c_stops_a_single_long_run_within_half_a_second(sigint_raises, which):
    if which == "valve":
        p = _slow_params()
        call = lambda: pdl.simulate_valve(p)  # noqa: E731
    else:
        p = pdl.Params()
        p["solver.h_max_s"] = 2e-7
        p["solver.max_steps"] = 1_000_000_000
        call = lambda: pdl.simulate_hil("mild", "pdl", p)  # noqa: E731
    fired = []
    timer = threading.Timer(0.5, lambda: (fired.append(time.monotonic()), os.kill(os.getpid(), signal.SIGINT)))
    t0 = time.monotonic()
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            call()
    finally:
        timer.cancel()
    stopped = time.monotonic()
    assert fired, f"the run ended after {stopped - t0:.2f} s, before the signal: not a long run"
    assert stopped - fired[0] < 0.5, f"took {stopped - fired[0]:.3f} s after the signal"


def test_ctrl_c_during_a_fine_grained_run_is_a_keyboard_interrupt_not_a_panic(sigint_raises):
    # The report: `simulate_valve(dt_out_s=1e-7)` and SIGINT after 1 s gave pyo3's
    # PanicException ("Failed to access NumPy array API capsule"), 7 of 7 tries.
    for _ in range(3):
        timer = _interrupt_after(0.2)
        try:
            with pytest.raises(KeyboardInterrupt):
                pdl.simulate_valve(dt_out_s=1e-7, max_trace_bytes=4 << 30)
                time.sleep(5)  # if the run ended first, the interrupt lands here
        finally:
            timer.cancel()


# --- item 2: the trajectory is bounded before the run ---------------------------------------


def test_a_trajectory_too_large_is_refused_in_milliseconds():
    t0 = time.monotonic()
    with pytest.raises(pdl.ParamError, match=r"dt_out_s = 1e-10: the trajectory would hold 1\.500e10 rows"):
        pdl.simulate_valve(dt_out_s=1e-10)
    assert time.monotonic() - t0 < 0.5
    with pytest.raises(pdl.ParamError, match="max_trace_bytes"):
        pdl.simulate_valve(dt_out_s=1e-6, max_trace_bytes=1000)
    r = pdl.simulate_valve(dt_out_s=1e-3, max_trace_bytes=10_000_000)
    assert len(r.t) > 1000
    p = pdl.Params()
    p["control.sample_hz"] = 900_000.0
    with pytest.raises(pdl.ParamError, match="control.sample_hz = 900000"):
        pdl.simulate_hil("mild", "pdl", p)


def test_a_study_table_too_large_for_memory_is_refused_before_any_run():
    with pytest.raises(pdl.ParamError, match="the table would take"):
        pdl.monte_carlo({"valve.ks": "norm:5%"}, samples=10**11)
    with pytest.raises(pdl.ParamError, match="a study has at most 2\\^40"):
        pdl.monte_carlo({"valve.ks": "norm:5%"}, samples=2**50)


# --- item 7: exceptions and Params pickle -----------------------------------------------------


def _raise_param_error_in_worker() -> None:
    pdl.Params()["valve.kss"] = 1.0


def _fail_a_run_in_worker() -> None:
    p = pdl.Params()
    p["solver.max_steps"] = 5
    pdl.simulate_valve(p)


def test_exceptions_live_in_an_importable_module_and_pickle():
    for cls in (pdl.PdlError, pdl.ParamError, pdl.SolverError, pdl.InternalError):
        assert cls.__module__ == "pdl"
        e = cls("a message")
        back = pickle.loads(pickle.dumps(e))
        assert type(back) is cls and str(back) == "a message"


def test_a_param_error_raised_in_a_process_pool_worker_reaches_the_parent_with_its_message():
    ctx = multiprocessing.get_context("fork")
    with ProcessPoolExecutor(max_workers=1, mp_context=ctx) as pool:
        with pytest.raises(pdl.ParamError, match="kss: no such parameter; closest: valve.ks"):
            pool.submit(_raise_param_error_in_worker).result(timeout=60)
        with pytest.raises(pdl.SolverError) as info:
            pool.submit(_fail_a_run_in_worker).result(timeout=60)
    assert info.value.kind == "max_steps_exceeded"
    assert info.value.t_s > 0
    assert len(info.value.partial.t) > 0


def test_params_pickle_to_equal_params():
    p = pdl.Params()
    p["valve.ks"] = 321.5
    p["valve.magnet"] = "reluctance"
    p["valve.l0"] = 3e-3
    back = pickle.loads(pickle.dumps(p))
    assert back == p
    assert back["valve.ks"] == 321.5 and back["valve.magnet"] == "reluctance"
    assert back != pdl.Params()


# --- item 8: a run takes a snapshot of its Params ---------------------------------------------


def test_changing_params_from_another_thread_while_runs_use_them_is_safe():
    p = pdl.Params()
    stop = threading.Event()
    errors = []

    def writer() -> None:
        i = 0
        while not stop.is_set():
            try:
                p["valve.ks"] = 330.0 + (i % 2) * 20.0
            except Exception as e:  # pragma: no cover - the failure this test looks for
                errors.append(e)
            i += 1

    t = threading.Thread(target=writer)
    t.start()
    try:
        for _ in range(100):
            r = pdl.simulate_valve(p, dt_out_s=1e-2)
            assert r.summary["dp_final_mpa"] > 0
    finally:
        stop.set()
        t.join()
    assert not errors, errors[:1]


# --- item 11: Python and NumPy types ----------------------------------------------------------


def test_numpy_scalars_are_accepted_as_numbers():
    table = pdl.monte_carlo({"valve.ks": "norm:5%"}, samples=np.int64(10), seed=np.uint64(7), n_jobs=np.int32(1))
    assert len(table["run"]) == 10
    same = pdl.monte_carlo({"valve.ks": "norm:5%"}, samples=10, seed=7, n_jobs=1)
    assert np.array_equal(np.asarray(table["dp_final_mpa"]), np.asarray(same["dp_final_mpa"]))
    r = pdl.simulate_valve(dt_out_s=np.float64(1e-3))
    assert r.summary["dp_final_mpa"] == pdl.simulate_valve(dt_out_s=1e-3).summary["dp_final_mpa"]
    p = pdl.Params()
    p["valve.ks"] = np.float32(330.0)
    p["valve.ks"] = np.int64(330)
    assert p["valve.ks"] == 330.0


@pytest.mark.parametrize(
    "call, needle",
    [
        (lambda: pdl.simulate_valve(dt_out_s=True), "dt_out_s = True: must be a number, not a bool"),
        (lambda: pdl.simulate_valve(dt_out_s="1e-4"), "dt_out_s = '1e-4': must be a number (an int or a float), not str"),
        (lambda: pdl.simulate_valve(dt_out_s=1e-4 + 0j), "must be a number (an int or a float), not complex"),
        (lambda: pdl.simulate_valve(dt_out_s=np.bool_(True)), "not a bool"),
        (lambda: pdl.monte_carlo({"valve.ks": "norm:5%"}, samples=10, n_jobs=-1), "n_jobs = -1: must be ≥ 1, or None for all cores"),
        (lambda: pdl.monte_carlo({"valve.ks": "norm:5%"}, samples=10, n_jobs=0), "n_jobs = 0: need at least 1"),
        (lambda: pdl.monte_carlo({"valve.ks": "norm:5%"}, samples=10, n_jobs=10**6), "n_jobs = 1000000: at most"),
        (lambda: pdl.monte_carlo({"valve.ks": "norm:5%"}, samples=2**64), "samples = 18446744073709551616: must be below 2^64"),
        (lambda: pdl.monte_carlo({"valve.ks": "norm:5%"}, samples=10.0), "samples = 10.0: must be a whole number"),
        (lambda: pdl.monte_carlo({"valve.ks": "norm:5%"}, samples=True), "not a bool"),
        (lambda: pdl.monte_carlo({"valve.ks": "norm:5%"}, samples=10, seed=-1), "seed = -1: must be ≥ 0"),
        (lambda: pdl.sweep({"valve.ks": [300, True]}), "valve.ks = True: must be a number, not a bool"),
        (lambda: pdl.sweep({"valve.ks": ["300"]}), "must be a number (an int or a float), not str"),
        (lambda: pdl.Params().__setitem__("valve.ks", "340"), "valve.ks = '340': must be a number (an int or a float), not str"),
        (lambda: pdl.Params().__setitem__("valve.ks", 340 + 1j), "must be a number (an int or a float), not complex"),
        (lambda: pdl.Params().__setitem__("valve.magnet", 3), "a choice field takes the option's name"),
        (lambda: pdl.Params().__setitem__("valve.magnet", "electret"), "valve.magnet = electret"),
    ],
)
def test_bad_number_types_raise_param_error(call, needle):
    with pytest.raises(pdl.ParamError) as info:
        call()
    assert needle in str(info.value), str(info.value)


def test_complex_and_masked_inputs_to_evaluate_are_refused():
    x = np.array([[340.0], [350.0]])
    with pytest.raises(pdl.ParamError, match="complex"):
        pdl.evaluate(x + 1j, ["valve.ks"])
    masked = np.ma.masked_array(x, mask=[[False], [True]])
    with pytest.raises(pdl.ParamError, match="masked"):
        pdl.evaluate(masked, ["valve.ks"])
    with pytest.raises(pdl.ParamError, match="bool"):
        pdl.evaluate(np.array([[True]]), ["valve.ks"])
    # A masked array with nothing masked is an ordinary array.
    same = pdl.evaluate(np.ma.masked_array(x, mask=False), ["valve.ks"])
    assert np.array_equal(same, pdl.evaluate(x, ["valve.ks"]))


def test_choice_fields_read_and_write_as_text():
    p = pdl.Params()
    assert p["valve.magnet"] == "reluctance"
    assert p.valve.magnet == "reluctance"
    assert p["solver.method"] == "rodas4"
    assert p["control.controller"] == "pdl"
    p["solver.method"] = "dp5"
    assert "method = \"dp5\"" in p.to_toml()
    with pytest.raises(pdl.ParamError, match="solver.method"):
        p["solver.method"] = "euler"
    assert p["solver.method"] == "dp5", "unchanged after a refused write"


# --- item 5: Params.from_toml reads as the CLI does --------------------------------------------


def test_params_from_a_device_or_fifo_are_refused_without_blocking(tmp_path):
    with pytest.raises(pdl.ParamError, match="is not a regular file"):
        pdl.Params.from_toml("/dev/zero")
    fifo = tmp_path / "f.toml"
    os.mkfifo(fifo)
    t0 = time.monotonic()
    with pytest.raises(pdl.ParamError, match="is not a regular file"):
        pdl.Params.from_toml(str(fifo))
    assert time.monotonic() - t0 < 1.0
    link = tmp_path / "z.csv"
    link.symlink_to("/dev/zero")
    with pytest.raises(pdl.ParamError, match="is not a regular file"):
        pdl.simulate_hil(str(link))


def test_a_long_line_in_a_bad_file_is_cut_in_the_message(tmp_path):
    path = tmp_path / "p.csv"
    path.write_text("y" * 1_000_000 + "\n0,0\n")
    with pytest.raises(pdl.ParamError) as info:
        pdl.simulate_hil(str(path))
    assert len(str(info.value)) < 400
    assert "(1000000 characters)" in str(info.value)
