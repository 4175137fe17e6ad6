"""Type stubs of the compiled half of `preload` (users call the functions of `preload`)."""

from os import PathLike
from typing import Any, Callable, Dict, List, Optional, Union

class PreloadError(Exception): ...
class InputError(PreloadError): ...
class NumericalError(PreloadError): ...

_Path = Union[str, PathLike[str]]
_Settle = Union[None, str, Callable[[List[Dict[str, Any]]], List[Dict[str, Any]]]]

def read(path: _Path, drop_degenerate: bool = False) -> Dict[str, Any]: ...
def write(groom: Any, path: _Path) -> None: ...
def generate(
    style: str = "wavy",
    strands: Optional[int] = None,
    points: Optional[int] = None,
    length: Optional[float] = None,
    seed: int = 0,
    units_per_meter: float = 1.0,
) -> Dict[str, Any]: ...
def run(
    groom: Any,
    method: Optional[str] = None,
    overrides: List[str] = ...,
    map: Optional[str] = None,
    settle: _Settle = None,
    progress: Optional[Callable[[Dict[str, Any]], None]] = None,
    colliders: Optional[_Path] = None,
) -> Dict[str, Any]: ...
def verify(
    groom: Any,
    overrides: List[str] = ...,
    settle: _Settle = None,
    tolerance: float = 1e-5,
    from_rest: bool = False,
    hold_map: bool = False,
    colliders: Optional[_Path] = None,
) -> Dict[str, Any]: ...
def settle(
    groom: Any,
    overrides: List[str] = ...,
    settle: _Settle = None,
    colliders: Optional[_Path] = None,
) -> Dict[str, Any]: ...
