"""The Rust extension module (crates/servoflow-py); use the functions of `servoflow` instead."""

from typing import Any, List, Optional, Tuple

import numpy as np
import numpy.typing as npt

class PipelineError(Exception): ...
class RunError(Exception): ...

def run(
    path: str,
    variant: Optional[str] = None,
    sets: List[Tuple[str, str]] = ...,
    seed: Optional[int] = None,
    out: Optional[str] = None,
) -> Tuple[List[str], npt.NDArray[np.float64], str]: ...
def ablate(
    path: str,
    out: str,
    variants: Optional[List[str]] = None,
    seeds: Optional[int] = None,
    sets: List[Tuple[str, str]] = ...,
    jobs: Optional[int] = None,
    baseline: Optional[str] = None,
) -> str: ...
def validate(path: str) -> int: ...
def blocks() -> str: ...
def register_block(
    name: str,
    class_: Any,
    inputs: List[Tuple[str, int]],
    outputs: List[Tuple[str, int]],
    params: List[Tuple[str, Any, str, str, List[Optional[float]], Optional[int]]],
    feedthrough: List[Tuple[str, str]],
    has_update: bool,
    doc: str,
) -> None: ...
