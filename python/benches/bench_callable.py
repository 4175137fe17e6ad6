"""The cost of the Python settle-callable path (run: python3 python/benches/bench_callable.py).

Settles per second on one groom (generated, 20 wavy strands of 12 points, 0.1 m, seed 5):
the in-process DER backend, a Python callable whose model is a linear sag (numpy work next to
nothing: the path's own cost per settle, numpy arrays and dicts across the boundary, the GIL), and the numpy
rod model of examples/python-settle as the callable.
"""

import sys
import time
from pathlib import Path

import numpy as np

import preload

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "examples/python-settle"))
import server  # noqa: E402

groom = preload.generate(style="wavy", strands=20, points=12, length=0.1, seed=5)


def sag(problems):
    """A linear sag, x = X + 1e-3 s^2 * a * w (w the distal weight of each vertex): numpy work
    next to nothing, so its time is the callable path's own cost per settle."""
    out = []
    for p in problems:
        rest = p["rest"]
        n = len(rest)
        a = p["load"]["gravity"] * p["load"]["factor"]
        w = np.cumsum(np.arange(n - 1, -1, -1.0)) - (n - 1)
        x = rest + 1e-3 * w[:, None] * a[None, :] / n**2
        x[0] = p["clamp"]["root"]
        for pin in p["pins"]:
            x[pin["vertex"]] = pin["position"]
        out.append({"positions": x, "status": "converged"})
    return out


def numpy_rod(problems):
    return [server.settle(p) for p in problems]


def measure(name, settle, repeat=3):
    best = None
    for _ in range(repeat):
        start = time.perf_counter()
        r = preload.run(groom, settle=settle)
        seconds = time.perf_counter() - start
        settles = r.report["totals"]["settle_calls"]
        rounds = r.report["rounds"]
        if best is None or seconds < best[0]:
            best = (seconds, settles, rounds)
    seconds, settles, rounds = best
    print(f"{name:28s} {settles:6d} settles {rounds:5d} rounds {seconds:8.3f} s "
          f"{settles / seconds:10.0f} settles/s {1e6 * seconds / settles:9.1f} us/settle")


measure("in-process newton/der", None)
measure("python callable, linear sag", sag)
measure("python callable, numpy rod", numpy_rod, repeat=1)
