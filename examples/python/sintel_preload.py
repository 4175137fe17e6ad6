"""Read Sintel, preload it, and plot it settled with and without preload (matplotlib, PNG).

    pip install ./python matplotlib        # the module and matplotlib
    python3 examples/python/sintel_preload.py sintel_python.png

Sintel (c) copyright Blender Foundation, durian.blender.org, CC-BY 3.0.
"""

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import preload  # noqa: E402

root = Path(__file__).resolve().parents[2]
out = sys.argv[1] if len(sys.argv) > 1 else "sintel_python.png"

groom = preload.read(root / "fixtures/grooms/sintel/sintel_hair.tfx")
config = {"scene.units_per_meter": 100}  # the .tfx file is in centimetres

# The groom as its own rest shape sags under gravity ...
sagged = preload.settle(groom, config=config)
# ... a preloaded rest shape settles back onto the groom.
result = preload.run(groom, config=config, progress=lambda p: None)
held = preload.settle(result.to_groom(), config=config)
check = preload.verify(result.to_groom(), config=config)
print(
    f"{groom}: {result.report['totals']['settle_calls']} settles, "
    f"{result.report['wall_seconds']:.2f} s; verify max residual {check.max_residual:.2e} L"
)

fig, axes = plt.subplots(1, 3, figsize=(12, 5), sharex=True, sharey=True)
panels = [
    ("the groom", groom.points),
    ("settled, preloaded rest shape", held.points),
    ("settled, groom as rest shape", sagged.points),
]
starts = np.concatenate([[0], np.cumsum(groom.curve_vertex_counts)])
for ax, (title, points) in zip(axes, panels):
    for a, b in zip(starts[:-1], starts[1:]):
        ax.plot(points[a:b, 0], points[a:b, 1], lw=0.5, color="#5b3a29")
    ax.set_title(title)
    ax.set_aspect("equal")
    ax.axis("off")
fig.suptitle("Sintel (c) Blender Foundation, CC-BY 3.0")
fig.savefig(out, dpi=120, bbox_inches="tight")
print("wrote", out)
