"""servoflow from Python: run and ablate TOML pipelines, read the results as NumPy arrays or a
pandas DataFrame, and write blocks in Python.

The simulation runs in Rust (the ``servoflow._native`` extension module, the same code as the
``servoflow`` command line) with the GIL released; a block written in Python takes the GIL back
for each of its calls. See ``docs/python.md``.

    >>> import servoflow
    >>> r = servoflow.run("pipelines/r1.toml", variant="classical")
    >>> r.summary["error_norm_px"]["mean"]        # doctest: +SKIP
    >>> r.signals["t"]                            # a NumPy array per signals.csv column
"""

from __future__ import annotations

import csv
import io
import json
import math
import numbers
import os
import shutil
import tempfile
from typing import Any, Callable, Dict, Iterable, List, Mapping, Optional, Sequence, Union

import numpy as np

from . import _native
from ._native import PipelineError, RunError

__all__ = [
    "run",
    "ablate",
    "validate",
    "blocks",
    "block",
    "param",
    "RunResult",
    "PipelineError",
    "RunError",
]

PathLike = Union[str, "os.PathLike[str]"]


def _toml_value(name: str, v: Any) -> str:
    """A Python value as the TOML text of a ``--set name=VALUE`` override."""
    if isinstance(v, (bool, np.bool_)):
        return "true" if v else "false"
    if isinstance(v, numbers.Integral):
        return str(int(v))
    if isinstance(v, numbers.Real):
        x = float(v)
        if not math.isfinite(x):
            raise ValueError(f"set[{name!r}]: {x} is not a finite number")
        return repr(x)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)  # a JSON string is a TOML basic string
    if isinstance(v, np.ndarray):
        v = v.tolist()
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(name, x) for x in v) + "]"
    raise TypeError(
        f"set[{name!r}]: {type(v).__name__} is not a TOML value "
        "(use a bool, int, float, str or a list of them)"
    )


def _sets(set: Optional[Mapping[str, Any]]) -> List[tuple]:
    if set is None:
        return []
    if not isinstance(set, Mapping):
        raise TypeError("set must be a dict {param name: value}")
    return [(str(k), _toml_value(str(k), v)) for k, v in set.items()]


def _seed(seed: Optional[int]) -> Optional[int]:
    if seed is None:
        return None
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    return int(seed)


class RunResult:
    """The result of :func:`run`.

    Attributes:
        summary: the run's summary, as ``summary.json`` (``wall_time_s`` is this run's).
        signals: column name (exactly as in ``signals.csv``: ``t``, ``block.port``,
            ``block.port[i]``) → 1-D NumPy array of float64, one value per tick. The arrays are
            views into :attr:`data` (no copy).
        columns: the column names, in ``signals.csv`` order.
        data: the whole recording, shape (ticks, columns), owning the engine's buffer.
    """

    __slots__ = ("summary", "signals", "columns", "data")

    def __init__(self, columns: List[str], data: np.ndarray, summary: Dict[str, Any]):
        self.columns = list(columns)
        self.data = data
        self.summary = summary
        self.signals = {c: data[:, j] for j, c in enumerate(self.columns)}

    def to_pandas(self):
        """The recording as a ``pandas.DataFrame`` with the ``signals.csv`` columns (needs pandas)."""
        try:
            import pandas as pd
        except ImportError as e:  # pragma: no cover - depends on the environment
            raise ImportError("RunResult.to_pandas() needs pandas: pip install pandas") from e
        return pd.DataFrame(self.data, columns=self.columns, copy=False)

    def __repr__(self) -> str:
        ticks = self.data.shape[0]
        return f"<servoflow.RunResult: {ticks} ticks, {len(self.columns)} columns>"


def run(
    path: PathLike,
    variant: Optional[str] = None,
    set: Optional[Mapping[str, Any]] = None,
    seed: Optional[int] = None,
    out: Optional[PathLike] = None,
) -> RunResult:
    """Runs a pipeline file, as ``servoflow run``.

    Args:
        path: the pipeline file (``.toml``).
        variant: ``[variants.NAME]`` to apply (``--variant``).
        set: ``[params]`` overrides (``--set name=value``), e.g. ``{"duration": 5.0}``.
        seed: the run seed (``--seed``).
        out: a folder to write ``summary.json``, ``signals.csv``, ``pipeline.toml`` and the
            figures into, as the command line does; written only when the run completes.

    Raises:
        PipelineError: the file or an argument is wrong (``FILE:LINE:COL: message`` lines).
        RunError: the run stopped early (nothing is written).
    """
    columns, data, summary = _native.run(
        os.fspath(path),
        variant,
        _sets(set),
        _seed(seed),
        None if out is None else os.fspath(out),
    )
    return RunResult(columns, data, json.loads(summary))


def _cell(s: str) -> Any:
    """A CSV cell as a Python value: empty → None, then int, then float, else the text."""
    if s == "":
        return None
    try:
        return int(s)
    except ValueError:
        pass
    try:
        return float(s)
    except ValueError:
        return s


def ablate(
    path: PathLike,
    variants: Optional[Sequence[str]] = None,
    seeds: int = 1,
    set: Optional[Mapping[str, Any]] = None,
    jobs: Optional[int] = None,
    baseline: Optional[str] = None,
    out: Optional[PathLike] = None,
) -> List[Dict[str, Any]]:
    """Runs every variant (or ``variants``) over ``seeds`` seeds in parallel, as ``servoflow
    ablate``, and returns the rows of ``ablation.csv`` as dicts (numbers as int/float, empty cells
    as None).

    ``seeds=1`` is the command line without ``--seeds``; ``jobs`` defaults to every core. Runs
    with Python blocks run in parallel too, but their Python calls take the GIL one at a time.
    Without ``out`` the folder is a temporary one, removed afterwards.

    Raises:
        PipelineError: the file or an argument is wrong (nothing is run).
        RunError: a run failed (its message names the run and carries the traceback).
    """
    if isinstance(seeds, bool) or not isinstance(seeds, numbers.Integral) or seeds < 1:
        raise ValueError(f"seeds must be an integer ≥ 1, got {seeds!r}")
    if jobs is not None and (not isinstance(jobs, numbers.Integral) or jobs < 1):
        raise ValueError(f"jobs must be an integer ≥ 1, got {jobs!r}")
    if isinstance(variants, str):
        variants = [variants]
    tmp = None
    if out is None:
        tmp = tempfile.mkdtemp(prefix="servoflow-ablate-")
        out = tmp
    try:
        text = _native.ablate(
            os.fspath(path),
            os.fspath(out),
            None if variants is None else [str(v) for v in variants],
            None if seeds == 1 else int(seeds),
            _sets(set),
            None if jobs is None else int(jobs),
            baseline,
        )
    finally:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)
    return [{k: _cell(v) for k, v in row.items()} for row in csv.DictReader(io.StringIO(text))]


def validate(path: PathLike) -> int:
    """Checks a pipeline file's base pipeline and every variant without running; returns the
    number of variants. Raises :class:`PipelineError` with ``FILE:LINE:COL`` lines."""
    return _native.validate(os.fspath(path))


def blocks() -> List[Dict[str, Any]]:
    """Every block type (built-in and registered Python blocks), as ``servoflow blocks --json``."""
    return json.loads(_native.blocks())


def _ports(cls: type, attr: str) -> List[tuple]:
    ports = getattr(cls, attr, {})
    if not isinstance(ports, Mapping):
        raise TypeError(f"{cls.__name__}.{attr} must be a dict {{port name: vector length}}")
    out = []
    for n, length in ports.items():
        if not isinstance(n, str) or not n.isidentifier():
            raise ValueError(f"{cls.__name__}.{attr}: port name {n!r} is not an identifier")
        if isinstance(length, bool) or not isinstance(length, numbers.Integral) or length < 1:
            raise ValueError(f"{cls.__name__}.{attr}[{n!r}]: the length must be an integer ≥ 1")
        out.append((n, int(length)))
    return out


def _feedthrough(cls: type, ins: List[tuple], outs: List[tuple]) -> List[tuple]:
    """(output, input) pairs; undeclared: every output depends on every input."""
    ft = getattr(cls, "feedthrough", None)
    every = [(o, i) for o, _ in outs for i, _ in ins]
    if ft is None or ft is True:
        return every
    if ft is False:
        return []
    if not isinstance(ft, Mapping):
        raise TypeError(
            f"{cls.__name__}.feedthrough must be True, False or a dict "
            "{output: [inputs it depends on within the tick]}"
        )
    pairs = []
    for o, deps in ft.items():
        if isinstance(deps, str):
            deps = [deps]
        pairs.extend((str(o), str(i)) for i in deps)
    return pairs


def _default(v: Any) -> Any:
    return v.tolist() if isinstance(v, (np.ndarray, np.generic)) else v


class param:
    """A declared parameter of a Python block, with its unit, doc and bounds (checked when the
    pipeline is validated, so a value out of range is a :class:`PipelineError` at its position in
    the TOML file). A plain default in ``params`` is ``param(default)``.

    Args:
        default: the value when the pipeline omits the key; its kind (bool, int, float, str, list
            of numbers, list of lists) is the kind the TOML value must have.
        unit: the physical unit, as ``servoflow.blocks()`` shows it ("-" for none).
        doc: what the parameter is for.
        min, max: inclusive bounds (≥, ≤) of a number or of each element of an array.
        gt, lt: strict bounds (>, <).
        max_len: most elements an array may hold.
    """

    __slots__ = ("default", "unit", "doc", "min", "gt", "max", "lt", "max_len")

    def __init__(self, default: Any, *, unit: str = "-", doc: str = "", min: Optional[float] = None,
                 gt: Optional[float] = None, max: Optional[float] = None,
                 lt: Optional[float] = None, max_len: Optional[int] = None):
        self.default, self.unit, self.doc = default, str(unit), str(doc)
        self.min, self.gt, self.max, self.lt, self.max_len = min, gt, max, lt, max_len

    def _decl(self, name: str) -> tuple:
        def num(v: Optional[float]) -> Optional[float]:
            return None if v is None else float(v)

        bounds = [num(self.min), num(self.gt), num(self.max), num(self.lt)]
        max_len = None if self.max_len is None else int(self.max_len)
        return (name, _default(self.default), self.unit, self.doc, bounds, max_len)

    def __repr__(self) -> str:
        return f"servoflow.param({self.default!r}, unit={self.unit!r})"


def block(name: str) -> Callable[[type], type]:
    """Registers a class as the block type ``name``, usable by name in any pipeline run from
    Python (:func:`run`, :func:`ablate`, :func:`validate`).

    The class declares ``inputs`` and ``outputs`` (port name → vector length), ``params`` (name →
    default; the kind of the default — bool, int, float, str, list of numbers, list of lists — is
    the kind the TOML value must have), optionally ``feedthrough`` (``{output: [inputs]}``, or
    False/True; undeclared, every output depends on every input), and the methods
    ``output(self, t, inputs) -> {output: value}`` and optionally ``update(self, t, inputs)``.
    A param declared with :class:`param` carries its unit, doc and bounds.
    ``inputs`` maps each input name to a fresh float64 array. Before ``__init__()`` (called with
    no arguments) runs, each param is set as an attribute (arrays as NumPy arrays), and so are
    ``dt`` (the block's sample period, s), ``seed`` and ``name`` (the instance name).
    """
    if not isinstance(name, str) or not name:
        raise TypeError("servoflow.block(name): name must be a non-empty string")

    def register(cls: type) -> type:
        if not isinstance(cls, type):
            raise TypeError("@servoflow.block decorates a class")
        if not callable(getattr(cls, "output", None)):
            raise TypeError(f"block `{name}`: {cls.__name__} has no output(self, t, inputs) method")
        ins, outs = _ports(cls, "inputs"), _ports(cls, "outputs")
        if not outs:
            raise ValueError(f"block `{name}`: {cls.__name__}.outputs declares no output")
        params = getattr(cls, "params", {})
        if not isinstance(params, Mapping):
            raise TypeError(f"{cls.__name__}.params must be a dict {{name: default}}")
        reserved = {"dt", "seed", "name", "output", "update"}
        for p in params:
            if not isinstance(p, str) or not p.isidentifier() or p in reserved:
                raise ValueError(f"block `{name}`: param name {p!r} is not allowed")
        doc = (cls.__doc__ or f"Python block {cls.__qualname__}").strip().splitlines()[0]
        _native.register_block(
            name,
            cls,
            ins,
            outs,
            [(d if isinstance(d, param) else param(d))._decl(p) for p, d in params.items()],
            _feedthrough(cls, ins, outs),
            callable(getattr(cls, "update", None)),
            doc,
        )
        return cls

    return register
