"""preload: rest shapes for hair grooms, so that a simulation under gravity settles back onto the
groom the artist made.

    import preload
    groom = preload.read("fixtures/examples/wavy.usda")
    result = preload.run(groom)                    # the fast closed-box method, DER rods
    print(result.report["totals"]["settle_calls"], result.rest_points.shape)
    result.to_groom().write("wavy_preloaded.usda")

Everything the CLI does with a groom is here, with numpy arrays in and out: ``read``,
``Groom.write``, ``generate``, ``run``, ``verify``, ``settle``. ``config`` takes the keys of the
CLI's ``--set`` (``{"material.model": "mass-spring"}`` or nested dicts). ``settle`` is a backend
name (``"newton"``, ``"qp"``) or a Python callable: the closed box, called with a batch of strand
problems (see ``settle_problem_doc``). Errors raise ``InputError`` (bad input, the CLI's exit 2)
or ``NumericalError`` (a run that could not finish), both ``PreloadError``. Ctrl-C stops a
running job at its next settle and raises ``KeyboardInterrupt``.
"""

from __future__ import annotations

import math
import os
from typing import Any, Callable, Dict, Iterable, List, Mapping, Optional, Sequence, Union

import numpy as np

from . import _native
from ._native import InputError, NumericalError, PreloadError

__all__ = [
    "Groom",
    "RunResult",
    "VerifyResult",
    "SettleResult",
    "read",
    "generate",
    "run",
    "verify",
    "settle",
    "PreloadError",
    "InputError",
    "NumericalError",
    "PreloadWarning",
]

STATUSES = (
    "converged",
    "iteration_cap",
    "line_search_stalled",
    "factorization_failed",
    "non_finite",
    "unstable",
)

settle_problem_doc = """A settle callable receives a list of problems, one dict per strand:
    id               int, the strand's index in the groom
    rest             (n, 3) float64, rest positions X (groom units)
    units_per_meter  float
    clamp            {"root": (3,), "tangent": (3,)}: the root is held at root, the first
                     segment along the unit tangent
    pins             [{"vertex": j, "position": (3,)}], sorted, the root excluded
    load             {"gravity": (3,) m/s^2, "factor": float}: force factor * m_i * gravity
    radii            (n,) float64 fibre radii (groom units) or None
    warm             {"positions": (n, 3), "state": (k,)} as this callable returned them, or None
and returns a list of dicts in the same order:
    positions        (n, 3) array-like, the equilibrium (groom units)
    state            optional 1-D array-like, handed back untouched as warm["state"]
    status           one of preload.STATUSES ("converged" only for a stable equilibrium)
    report           optional {"solver_iterations": int, "residual": float, ...}
These are the fields of the settle protocol (docs/settle-protocol.md)."""


def _points(name: str, value: Any) -> np.ndarray:
    try:
        array = np.ascontiguousarray(value, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise InputError(f"{name} must be an N×3 array of numbers: {e}") from None
    if array.ndim != 2 or array.shape[1] != 3:
        raise InputError(f"{name} must be an N×3 array (3 columns), got shape {array.shape}")
    return array


class Groom:
    """A hair groom: linear curves, root first, every per-vertex array one entry per point.

    Attributes (numpy arrays; assign new ones freely, they are checked when used):
        points               (N, 3) float64, groom units
        curve_vertex_counts  (S,) int64, vertices of each strand, in order
        widths               (N,) float64 diameters, or None
        rest_points          (N, 3) float64 rest shape (a preload's result), or None
        pinned               (N,) bool pinned flags, or None
        primvars             dict name -> (N,) float64 (artist maps, preload:compensation)
        up_axis              "Y" or "Z"
        units_per_meter      float (100 for centimetres)
        groups               list of (name, curve count): the file's curve prims, kept on write
    """

    def __init__(
        self,
        points: Any,
        curve_vertex_counts: Any,
        widths: Any = None,
        rest_points: Any = None,
        pinned: Any = None,
        primvars: Optional[Mapping[str, Any]] = None,
        up_axis: str = "Y",
        units_per_meter: float = 1.0,
        groups: Optional[Sequence[tuple]] = None,
    ) -> None:
        self.points = points
        self.curve_vertex_counts = curve_vertex_counts
        self.widths = widths
        self.rest_points = rest_points
        self.pinned = pinned
        self.primvars = dict(primvars or {})
        self.up_axis = up_axis
        self.units_per_meter = units_per_meter
        self.groups = list(groups or [])
        # Checked and stored in the layout the compiled half reads.
        self.__dict__.update(self._native().__dict__)

    @classmethod
    def _from_native(cls, d: Dict[str, Any]) -> "Groom":
        g = cls.__new__(cls)
        g.__dict__.update(d)
        return g

    @property
    def strand_count(self) -> int:
        """Number of strands."""
        return int(len(self.curve_vertex_counts))

    @property
    def vertex_count(self) -> int:
        """Number of vertices."""
        return int(len(self.points))

    def strand(self, s: int) -> np.ndarray:
        """The points of strand ``s`` (a view)."""
        start = int(np.sum(self.curve_vertex_counts[:s]))
        return self.points[start : start + int(self.curve_vertex_counts[s])]

    def write(self, path: Union[str, "os.PathLike[str]"]) -> None:
        """Write the groom (format by extension: .usda, .usdc, .usd, .usdz, .hair, .obj,
        .json), atomically: a failure leaves no partial file. What the format cannot store
        (rest points in .hair, f32 precision in USD, ...) is said in a ``PreloadWarning``, as
        ``preload convert`` warns."""
        import warnings

        for lost in _native.write(self._native(), path):
            warnings.warn(lost, PreloadWarning, stacklevel=2)

    def copy(self) -> "Groom":
        """A deep copy (no array shared with this groom)."""
        g = Groom._from_native(dict(self._native().__dict__))
        for name in ("points", "curve_vertex_counts", "widths", "rest_points", "pinned"):
            value = getattr(g, name)
            if value is not None:
                setattr(g, name, value.copy())
        g.primvars = {k: v.copy() for k, v in g.primvars.items()}
        g.groups = list(g.groups)
        return g

    def _native(self) -> "Groom":
        """This groom with its arrays in the layout the compiled half reads (native-endian,
        contiguous float64/int64/bool; no copy where they are already so); counts must be
        whole numbers and pinned flags booleans."""
        g = Groom.__new__(Groom)
        g.points = _points("points", self.points)
        counts = np.asarray(self.curve_vertex_counts)
        if counts.dtype.kind == "f" and not np.all(np.mod(counts, 1) == 0):
            raise InputError("curve_vertex_counts must be whole numbers")
        if counts.dtype.kind not in "iuf":
            raise InputError(f"curve_vertex_counts must be integers, got dtype {counts.dtype}")
        g.curve_vertex_counts = np.ascontiguousarray(counts, dtype=np.int64)
        g.widths = None if self.widths is None else np.ascontiguousarray(self.widths, dtype=np.float64)
        g.rest_points = None if self.rest_points is None else _points("rest_points", self.rest_points)
        if self.pinned is None:
            g.pinned = None
        else:
            pinned = np.asarray(self.pinned)
            if pinned.dtype.kind != "b" and not (
                pinned.dtype.kind in "iu" and np.all((pinned == 0) | (pinned == 1))
            ):
                raise InputError("pinned must be booleans (or 0/1)")
            g.pinned = np.ascontiguousarray(pinned, dtype=bool)
        if not isinstance(self.primvars, Mapping):
            raise InputError("primvars must be a dict of name: per-vertex values")
        g.primvars = {str(k): np.ascontiguousarray(v, dtype=np.float64) for k, v in self.primvars.items()}
        if self.up_axis not in ("Y", "Z", "y", "z"):
            raise InputError(f'up_axis must be "Y" or "Z", got {self.up_axis!r}')
        g.up_axis = self.up_axis
        try:
            g.units_per_meter = float(self.units_per_meter)
        except (TypeError, ValueError):
            raise InputError(f"units_per_meter must be a number, got {self.units_per_meter!r}") from None
        g.groups = [(str(n), int(c)) for n, c in self.groups]
        return g

    def __repr__(self) -> str:
        return (
            f"Groom({self.strand_count} strands, {self.vertex_count} vertices, "
            f"up {self.up_axis}, {self.units_per_meter:g} units/m)"
        )


class PreloadWarning(UserWarning):
    """Data a file format cannot store (``Groom.write``)."""


class RunResult:
    """A preload's result.

    Attributes:
        rest_points   (N, 3) float64, the rest shape
        pinned        (N,) bool, the fail-safe pins a simulation must hold
        compensation  (N,) float64, the fraction of gravity each vertex compensates (artist map)
        report        dict, the keys of the CLI's report JSON (method, backend, settings, load,
                      strands, totals, drive, batches, ..., map, config)
        failed        bool, whether some strand could not be preloaded even pinned
    """

    def __init__(self, d: Dict[str, Any]) -> None:
        self._groom = d["groom"]
        self.rest_points: np.ndarray = d["rest_points"]
        self.pinned: np.ndarray = d["pinned"]
        self.compensation: np.ndarray = d["compensation"]
        self.report: Dict[str, Any] = d["report"]
        self.failed: bool = d["failed"]

    def to_groom(self) -> Groom:
        """The goal groom with the rest shape, pins (and compensation), as ``preload run``
        writes it (a new copy at every call)."""
        return Groom._from_native(dict(self._groom)).copy()


class VerifyResult:
    """A verify's result: ``passed``, ``max_residual`` (over strand length) and the ``report``
    dict (the CLI's verify report)."""

    def __init__(self, report: Dict[str, Any]) -> None:
        self.report = report
        self.passed: bool = report["passed"]
        self.max_residual: float = report["max_residual"]


class SettleResult:
    """A settle's result: ``points`` (N, 3) and the ``report`` dict (backend, totals, strands)."""

    def __init__(self, d: Dict[str, Any]) -> None:
        self._groom = d["groom"]
        self.points: np.ndarray = d["points"]
        self.report: Dict[str, Any] = d["report"]

    def to_groom(self) -> Groom:
        """The settled groom (settled points, the rest shape and pins kept), as ``preload
        settle`` writes it (a new copy at every call)."""
        return Groom._from_native(dict(self._groom)).copy()


def read(path: Union[str, "os.PathLike[str]"], drop_degenerate: bool = False) -> Groom:
    """Read a groom file (.usda, .hair, .tfx, .obj, .json); ``drop_degenerate`` removes strands
    the CLI would refuse (``--drop-degenerate``)."""
    return Groom._from_native(_native.read(path, drop_degenerate))


def generate(
    style: str = "wavy",
    strands: Optional[int] = None,
    points: Optional[int] = None,
    length: Optional[float] = None,
    seed: int = 0,
    units_per_meter: float = 1.0,
) -> Groom:
    """A synthetic groom, as ``preload generate`` (``style``: straight, wavy, curly, draped,
    cantilever, column; ``length`` in metres)."""
    for name, value in (("strands", strands), ("points", points), ("seed", seed)):
        if value is not None and (not isinstance(value, (int, np.integer)) or value < 0):
            raise InputError(f"{name} must be a non-negative integer, got {value!r}")
    return Groom._from_native(_native.generate(style, strands, points, length, seed, units_per_meter))


def _toml_value(key: str, value: Any) -> str:
    if isinstance(value, np.generic):  # before float: np.float64 is a float whose repr is not TOML
        return _toml_value(key, value.item())
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            raise InputError(f"config {key}: {value} is not a finite number")
        return repr(value)
    if isinstance(value, str):
        import json

        return json.dumps(value)
    if isinstance(value, (list, tuple, np.ndarray)):
        return "[" + ", ".join(_toml_value(key, v.item() if isinstance(v, np.generic) else v) for v in value) + "]"
    raise InputError(f"config {key}: a {type(value).__name__} is not a configuration value")


def _overrides(config: Optional[Mapping[str, Any]], prefix: str = "") -> List[str]:
    """``--set`` items of a config dict (nested dicts or dotted keys)."""
    if config is not None and not isinstance(config, Mapping):
        raise InputError(f"config must be a dict of --set keys, got {type(config).__name__}")
    out: List[str] = []
    for key, value in (config or {}).items():
        full = f"{prefix}{key}"
        if isinstance(value, Mapping):
            out.extend(_overrides(value, full + "."))
        else:
            out.append(f"{full}={_toml_value(full, value)}")
    return out


def _check_groom(groom: Any) -> Groom:
    if not isinstance(groom, Groom):
        raise InputError(f"expected a preload.Groom, got {type(groom).__name__}")
    return groom._native()


def _check_type(name: str, value: Any, kinds: tuple, what: str) -> None:
    if value is not None and not isinstance(value, kinds):
        raise InputError(f"{name} must be {what}, got {type(value).__name__}")


def run(
    groom: Groom,
    method: Optional[str] = None,
    config: Optional[Mapping[str, Any]] = None,
    map: Optional[str] = None,
    settle: Union[None, str, Callable[[List[Dict[str, Any]]], List[Dict[str, Any]]]] = None,
    progress: Optional[Callable[[Dict[str, Any]], None]] = None,
    colliders: Optional[str] = None,
    strict: bool = False,
) -> RunResult:
    """Preload ``groom``: rest shapes that settle back onto ``groom.points`` under gravity.

    method    "fast" (the default) or "paper" (the faithful Algorithm 1)
    config    the CLI's ``--set`` keys, e.g. {"material.model": "mass-spring",
              "scene.units_per_meter": 100}
    map       name of a per-vertex primvar in [0, 1]: the artist map
    settle    "newton" (default), "qp" (with ``colliders``, a scene TOML) or a callable (the
              closed box; see ``preload.settle_problem_doc``)
    progress  called with dicts {method, step, steps, strands_done, strands, settles, finished}
    strict    raise NumericalError when a strand could not be preloaded
    """
    native = _check_groom(groom)
    _check_type("method", method, (str,), '"fast" or "paper"')
    _check_type("map", map, (str,), "a primvar name")
    if progress is not None and not callable(progress):
        raise InputError(f"progress must be callable, got {type(progress).__name__}")
    d = _native.run(native, method, _overrides(config), map, settle, progress, colliders)
    result = RunResult(d)
    if strict and result.failed:
        raise NumericalError(f"{result.report['totals']['failed']} strand(s) could not be preloaded")
    return result


def verify(
    groom: Groom,
    config: Optional[Mapping[str, Any]] = None,
    settle: Union[None, str, Callable[[List[Dict[str, Any]]], List[Dict[str, Any]]]] = None,
    tolerance: float = 1e-5,
    from_rest: bool = False,
    hold_map: bool = False,
    colliders: Optional[str] = None,
    strict: bool = False,
) -> VerifyResult:
    """Settle ``groom``'s rest shape under full gravity with its pins, from the groom (as a
    simulation starts), and measure the largest residual over strand length (``preload
    verify``). ``strict`` raises NumericalError when it does not pass."""
    native = _check_groom(groom)
    _check_type("tolerance", tolerance, (int, float), "a number")
    result = VerifyResult(
        _native.verify(native, _overrides(config), settle, float(tolerance), from_rest, hold_map, colliders)
    )
    if strict and not result.passed:
        raise NumericalError(
            f"verify failed: max residual {result.max_residual:.3g} of the strand length "
            f"(tolerance {tolerance:g})"
        )
    return result


def settle(
    groom: Groom,
    config: Optional[Mapping[str, Any]] = None,
    settle: Union[None, str, Callable[[List[Dict[str, Any]]], List[Dict[str, Any]]]] = None,
    colliders: Optional[str] = None,
) -> SettleResult:
    """Static equilibrium under gravity of ``groom``'s rest shape (``rest_points``, else
    ``points``) with its pinned flags as pins (``preload settle``)."""
    native = _check_groom(groom)
    return SettleResult(_native.settle(native, _overrides(config), settle, colliders))


