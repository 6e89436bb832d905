"""Type stubs of the servoflow Python package (see docs/python.md)."""

import os
from typing import Any, Callable, Dict, List, Mapping, Optional, Protocol, Sequence, TypeVar, Union

import numpy as np
import numpy.typing as npt

PathLike = Union[str, os.PathLike[str]]
ParamValue = Union[bool, int, float, str, Sequence[Any], npt.NDArray[Any]]

class PipelineError(Exception):
    """A pipeline file or argument is wrong: one `FILE:LINE:COL: message` line per error."""

class RunError(Exception):
    """A run stopped early; for a Python block, the message carries its traceback."""

class RunResult:
    summary: Dict[str, Any]
    signals: Dict[str, npt.NDArray[np.float64]]
    columns: List[str]
    data: npt.NDArray[np.float64]
    def to_pandas(self) -> Any: ...

def run(
    path: PathLike,
    variant: Optional[str] = None,
    set: Optional[Mapping[str, ParamValue]] = None,
    seed: Optional[int] = None,
    out: Optional[PathLike] = None,
) -> RunResult: ...
def ablate(
    path: PathLike,
    variants: Optional[Sequence[str]] = None,
    seeds: int = 1,
    set: Optional[Mapping[str, ParamValue]] = None,
    jobs: Optional[int] = None,
    baseline: Optional[str] = None,
    out: Optional[PathLike] = None,
) -> List[Dict[str, Union[str, int, float, None]]]: ...
def validate(path: PathLike) -> int: ...
def blocks() -> List[Dict[str, Any]]: ...

class param:
    default: Any
    unit: str
    doc: str
    min: Optional[float]
    gt: Optional[float]
    max: Optional[float]
    lt: Optional[float]
    max_len: Optional[int]
    def __init__(
        self,
        default: ParamValue,
        *,
        unit: str = "-",
        doc: str = "",
        min: Optional[float] = None,
        gt: Optional[float] = None,
        max: Optional[float] = None,
        lt: Optional[float] = None,
        max_len: Optional[int] = None,
    ) -> None: ...

class BlockClass(Protocol):
    inputs: Mapping[str, int]
    outputs: Mapping[str, int]
    params: Mapping[str, Union[ParamValue, param]]
    def output(self, t: float, inputs: Dict[str, npt.NDArray[np.float64]]) -> Mapping[str, Any]: ...

_C = TypeVar("_C", bound=type)

def block(name: str) -> Callable[[_C], _C]: ...
