#!/usr/bin/env python3
"""An inexact settle server for the tests: the example numpy server of examples/python-settle
with a production solver's shortcuts, which preload must not certify.

    inexact_server.py iterations N   stop after N Newton iterations and say `converged`
    inexact_server.py tolerance T    stop at a force residual below T of the strand weight
"""

import pathlib
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[3] / "examples" / "python-settle"))
import server  # noqa: E402

kind, value = sys.argv[1], sys.argv[2]
if kind == "iterations":
    server.MAX_ITERATIONS = int(value)
    solve = server.Strand.solve

    def lying_solve(self, start):
        x, status, iterations, residual = solve(self, start)
        return x, "converged" if status == "iteration_cap" else status, iterations, residual

    server.Strand.solve = lying_solve
elif kind == "tolerance":
    server.TOLERANCE = float(value)
else:
    sys.exit(f"unknown shortcut {kind!r}")
server.main()
