"""The Python module against the CLI: same files, same results bit for bit, a pure-Python settle
callable as the closed box, errors as exceptions, Ctrl-C.

Run by `cargo test` (python/tests/pytest_suite.rs), which sets PRELOAD_CLI and PRELOAD_WORKSPACE.
"""

import json
import os
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

import preload

WORKSPACE = Path(os.environ.get("PRELOAD_WORKSPACE", Path(__file__).resolve().parents[2]))
CLI = os.environ.get("PRELOAD_CLI", "preload")
EXAMPLE = WORKSPACE / "fixtures/examples/wavy.usda"
SINTEL = WORKSPACE / "fixtures/grooms/sintel/sintel_hair.tfx"
sys.path.insert(0, str(WORKSPACE / "examples/python-settle"))
import server as numpy_rod  # noqa: E402  (the independent numpy rod model)


def cli(*args):
    out = subprocess.run([CLI, *map(str, args)], capture_output=True, text=True)
    return out


def test_read_write_round_trips_agree_with_the_cli(tmp_path):
    for source in [EXAMPLE, SINTEL]:
        g = preload.read(source)
        assert g.points.dtype == np.float64 and g.points.shape == (g.vertex_count, 3)
        assert g.curve_vertex_counts.sum() == g.vertex_count
        for ext in ["json", "usda"]:
            ours = tmp_path / f"py.{ext}"
            theirs = tmp_path / f"cli.{ext}"
            g.write(ours)
            assert cli("convert", source, theirs).returncode == 0
            assert ours.read_bytes() == theirs.read_bytes(), (source, ext)
            back = preload.read(ours)
            np.testing.assert_array_equal(back.points, preload.read(theirs).points)
            if ext == "json":
                np.testing.assert_array_equal(back.points, g.points)
    # A groom built from arrays, with every optional field, survives a JSON round trip exactly.
    rng = np.random.default_rng(1)
    points = np.cumsum(rng.normal(0.0, 0.01, (12, 3)), axis=0)
    g = preload.Groom(
        points,
        [5, 7],
        widths=np.full(12, 8e-5),
        rest_points=points + 1e-3,
        pinned=np.arange(12) % 5 == 1,
        primvars={"map": np.linspace(0, 1, 12)},
        up_axis="Z",
        units_per_meter=100.0,
    )
    g.write(tmp_path / "built.json")
    back = preload.read(tmp_path / "built.json")
    for name in ["points", "curve_vertex_counts", "widths", "rest_points", "pinned"]:
        np.testing.assert_array_equal(getattr(back, name), getattr(g, name))
    np.testing.assert_array_equal(back.primvars["map"], g.primvars["map"])
    assert (back.up_axis, back.units_per_meter) == ("Z", 100.0)


def test_run_and_verify_on_the_bundled_example_equal_the_cli_bit_for_bit(tmp_path):
    for method, extra in [("fast", []), ("paper", ["--steps", "5"])]:
        out = tmp_path / f"cli_{method}.usda"
        report = tmp_path / f"cli_{method}.json"
        r = cli("run", EXAMPLE, "-o", out, "--method", method, "--report", report, "-q", *extra)
        assert r.returncode == 0, r.stderr
        g = preload.read(EXAMPLE)
        config = {"preload": {"steps": 5}} if method == "paper" else {}
        result = preload.run(g, method=method, config=config)
        theirs = preload.read(out)
        np.testing.assert_array_equal(result.rest_points, theirs.rest_points)
        np.testing.assert_array_equal(result.pinned, theirs.pinned)
        ours = tmp_path / f"py_{method}.usda"
        result.to_groom().write(ours)
        assert ours.read_bytes() == out.read_bytes()
        cli_report = json.loads(report.read_text())
        assert result.report["strands"] == cli_report["strands"]
        assert result.report["totals"] == cli_report["totals"]
        for key in cli_report:
            if key not in ("command", "input", "output"):
                assert key in result.report, key
    # verify, from the CLI's file, agrees with the CLI's verify report.
    vreport = tmp_path / "verify.json"
    r = cli("verify", tmp_path / "cli_fast.usda", "--report", vreport, "-q")
    assert r.returncode == 0, r.stderr
    v = preload.verify(preload.read(tmp_path / "cli_fast.usda"))
    theirs = json.loads(vreport.read_text())
    assert v.passed and v.max_residual == theirs["max_residual"]
    assert v.report["strands"] == theirs["strands"]
    # settle agrees too.
    r = cli("settle", EXAMPLE, "-o", tmp_path / "settled.json", "-q")
    assert r.returncode == 0, r.stderr
    s = preload.settle(preload.read(EXAMPLE))
    np.testing.assert_array_equal(s.points, preload.read(tmp_path / "settled.json").points)


def numpy_settle(problems):
    """The closed box in pure Python: the numpy rod model of examples/python-settle."""
    return [numpy_rod.settle(p) for p in problems]


def test_a_python_settle_callable_preloads_a_small_groom():
    g = preload.generate(style="wavy", strands=20, points=12, length=0.1, seed=5)
    events = []
    result = preload.run(g, settle=numpy_settle, progress=events.append)
    assert result.report["backend"] == "python/numpy_settle"
    assert result.report["drive"] == "lock_step"
    assert result.report["totals"]["failed"] == 0
    assert events[-1]["finished"] and events[-1]["strands_done"] == 20
    assert events[-1]["settles"] == result.report["totals"]["settle_calls"]
    v = preload.verify(result.to_groom(), settle=numpy_settle)
    assert v.passed and v.max_residual <= 1e-5, v.max_residual
    # The model is not this project's: the in-process DER rods do not hold these rest shapes.
    assert not preload.verify(result.to_groom()).passed


def test_config_keys_nested_or_dotted_are_the_clis_set():
    g = preload.read(EXAMPLE)
    a = preload.run(g, config={"material": {"model": "mass-spring"}})
    b = preload.run(g, config={"material.model": "mass-spring"})
    np.testing.assert_array_equal(a.rest_points, b.rest_points)
    assert a.report["config"]["material"]["model"] == "mass-spring"
    assert a.report["backend"] == "newton/mass-spring"


def test_errors_are_exceptions_with_the_clis_messages(tmp_path):
    with pytest.raises(preload.InputError, match="nonexistent.usda"):
        preload.read(tmp_path / "nonexistent.usda")
    g = preload.read(EXAMPLE)
    with pytest.raises(preload.InputError, match="materiel"):
        preload.run(g, config={"materiel.model": "der"})
    with pytest.raises(preload.InputError, match="method"):
        preload.run(g, method="slow")
    with pytest.raises(preload.InputError, match="settle must be"):
        preload.run(g, settle="gpu")
    bad = g.copy()
    bad.curve_vertex_counts = bad.curve_vertex_counts[:-1]
    with pytest.raises(preload.InputError):
        preload.run(bad)
    with pytest.raises(preload.InputError, match="3 columns"):
        preload.Groom(np.zeros((4, 2)), [4]).write(tmp_path / "x.json")
    assert not (tmp_path / "x.json").exists()
    assert issubclass(preload.InputError, preload.PreloadError)
    assert issubclass(preload.NumericalError, preload.PreloadError)

    # A settle callable's own exception comes back as it was raised.
    def raising(problems):
        raise ValueError("the GPU is on fire")

    with pytest.raises(ValueError, match="GPU is on fire"):
        preload.run(g, settle=raising)

    # A callable that breaks the contract is an InputError naming the strand and the fault.
    def short(problems):
        return numpy_settle(problems)[:-1]

    with pytest.raises(preload.InputError, match="returned 23 answers for 24 strands"):
        preload.run(g, settle=short)

    def unknown(problems):
        return [dict(a, status="mostly") for a in numpy_settle(problems)]

    with pytest.raises(preload.InputError, match="strand 0: unknown status `mostly`"):
        preload.run(g, settle=unknown)

    def not_finite(problems):
        out = numpy_settle(problems)
        out[0]["positions"][1][0] = float("nan")
        return out

    with pytest.raises(preload.InputError, match="non-finite"):
        preload.run(g, settle=not_finite)

    # strict: numerical failure raises.
    v = preload.verify(g)
    assert not v.passed
    with pytest.raises(preload.NumericalError, match="verify failed"):
        preload.verify(g, strict=True)


def test_ctrl_c_stops_a_long_run_at_its_next_settle():
    script = textwrap.dedent(
        f"""
        import os, signal, sys, threading, time
        sys.path.insert(0, {str(WORKSPACE / "examples/python-settle")!r})
        import preload, server
        # As in an interactive session: a process started in the background (a CI job) may
        # inherit SIGINT ignored, and Python then installs no KeyboardInterrupt handler.
        signal.signal(signal.SIGINT, signal.default_int_handler)
        g = preload.generate(style="wavy", strands=8, points=12, length=0.1, seed=2)
        def slow(problems):
            time.sleep(0.05)
            return [server.settle(p) for p in problems]
        threading.Timer(1.0, lambda: os.kill(os.getpid(), signal.SIGINT)).start()
        start = time.monotonic()
        try:
            preload.run(g, settle=slow, method="paper")
        except KeyboardInterrupt:
            print("interrupted after", round(time.monotonic() - start, 2))
            sys.exit(0)
        print("finished")
        sys.exit(1)
        """
    )
    started = time.monotonic()
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stdout + out.stderr
    assert "interrupted after" in out.stdout
    seconds = float(out.stdout.split()[-1])
    assert seconds < 3.0, out.stdout
    assert time.monotonic() - started < 30


def test_review_findings_hold(tmp_path):
    g = preload.read(EXAMPLE)
    small = preload.generate(style="wavy", strands=3, points=8, length=0.1, seed=1)
    # A progress callback may start another run: it runs on the calling thread, not the pool.
    nested = []
    preload.run(g, progress=lambda d: nested.append(preload.run(small)) if len(nested) < 2 else None)
    assert len(nested) == 2
    # A progress callback that raises stops the run and is not called again.
    calls = []

    def failing(d):
        calls.append(d)
        if len(calls) == 3:
            raise RuntimeError("stop")

    with pytest.raises(RuntimeError, match="stop"):
        preload.run(g, progress=failing)
    assert len(calls) == 3
    # numpy scalars are configuration values.
    a = preload.run(g, config={"scene.units_per_meter": np.float64(1.0)})
    b = preload.run(g)
    np.testing.assert_array_equal(a.rest_points, b.rest_points)
    # copy() and to_groom() share no array.
    h = g.copy()
    h.points[0, 0] += 1.0
    assert h.points[0, 0] != g.points[0, 0]
    first = b.to_groom()
    first.points[0, 0] += 1.0
    assert b.to_groom().points[0, 0] != first.points[0, 0]
    # What a format cannot store is a warning, as `preload convert` warns.
    with pytest.warns(preload.PreloadWarning, match="cannot store"):
        b.to_groom().write(tmp_path / "lossy.hair")
    # Sizes that cannot be allocated are refused, not attempted.
    with pytest.raises(preload.InputError, match="at most 100000000 vertices"):
        preload.generate(strands=10**12)
    with pytest.raises(preload.InputError, match="non-negative integer"):
        preload.generate(strands=-1)
    with pytest.raises(preload.InputError, match="whole numbers"):
        preload.Groom(g.points, g.curve_vertex_counts + 0.5)
    with pytest.raises(preload.InputError, match="method must be"):
        preload.run(g, method=1)
    with pytest.raises(preload.InputError, match="config must be a dict"):
        preload.run(g, config="a=b")

    # A callable's non-numeric or complex answers are InputErrors naming the strand.
    def text(problems):
        return [dict(a, positions="abc") for a in numpy_settle(problems)]

    with pytest.raises(preload.InputError, match="strand 0: `positions`"):
        preload.run(g, settle=text)

    def complex_positions(problems):
        return [dict(a, positions=np.asarray(a["positions"]) + 0j) for a in numpy_settle(problems)]

    with pytest.raises(preload.InputError, match="real numbers"):
        preload.run(g, settle=complex_positions)
