"""armctl from Python: robot manipulators with LuGre joint friction and their
tracking controllers.

The same simulator as the ``armctl`` command line, with the same numbers:

- :func:`run` runs a scenario: ``Run.trajectory`` holds the columns of the
  CLI's ``trajectory.csv`` and ``Run.summary`` the dict of ``summary.json``;
- :class:`Scenario` loads, validates, prints and modifies scenarios;
- :class:`Controller` is a scenario's controller to step in your own loop;
- :func:`sweep` returns the columns of ``armctl sweep``'s ``runs.csv``,
  :func:`compare` the runs of ``armctl compare``;
- :class:`Arm` evaluates an arm's rigid-body dynamics, :mod:`armctl.friction`
  the friction laws.

Bad input raises ``ValueError`` with the CLI's message. A run that diverges
is not an error: it returns its data up to that point, with
``completed = False``. Long calls release the GIL and show progress only
when asked (``progress=True``, or a callable). See ``docs/PYTHON.md``.
"""

from __future__ import annotations

import os
import sys
from typing import Any, Callable, Dict, Iterable, Optional, Sequence, Tuple, Union

import numpy as np

from . import friction
from ._armctl import Arm, Controller, Run, Scenario, __version__
from ._armctl import compare as _compare
from ._armctl import metric_names
from ._armctl import run as _run
from ._armctl import sweep as _sweep

__all__ = [
    "Arm",
    "Controller",
    "Run",
    "Scenario",
    "compare",
    "friction",
    "metric_names",
    "run",
    "sweep",
    "__version__",
]

PathLike = Union[str, "os.PathLike[str]"]
ScenarioLike = Union[Scenario, PathLike]
Progress = Union[bool, Callable[..., Any], None]


def _run_progress(duration: float) -> Callable[[float], None]:
    def show(t: float) -> None:
        sys.stderr.write(f"\rarmctl: {t:.1f} / {duration:g} s simulated")
        sys.stderr.flush()

    return show


def _sweep_progress() -> Callable[[int, int], None]:
    def show(done: int, total: int) -> None:
        sys.stderr.write(f"\rarmctl: {done}/{total} runs")
        sys.stderr.flush()

    return show


def _as_scenario(scenario: ScenarioLike) -> Scenario:
    if isinstance(scenario, Scenario):
        return scenario
    return Scenario.from_file(scenario)


def run(scenario: ScenarioLike, progress: Progress = False) -> Run:
    """Runs a scenario, as ``armctl run`` does, without writing files.

    ``scenario`` is a :class:`Scenario` (for TOML text:
    ``Scenario.from_toml(text)``) or the path of a scenario file.

    Returns a :class:`Run`: ``trajectory`` (column name -> 1-D float64 array,
    exactly the columns and values of ``trajectory.csv``), ``summary`` (the
    dict of ``summary.json``), ``completed``. A run that diverges returns its
    data up to that point with ``completed = False``; bad input raises
    ``ValueError`` with the CLI's message.

    ``progress``: ``True`` prints the simulated time to stderr now and then;
    a callable is called with the simulated time (s). The GIL is released
    while the run goes on.
    """
    s = _as_scenario(scenario)
    if progress is True:
        callback: Optional[Callable[..., Any]] = _run_progress(s.duration)
    elif callable(progress):
        callback = progress
    else:
        callback = None
    result = _run(s, callback)
    if progress is True:
        sys.stderr.write("\n")
    return result


def _parse_shard(shard: Union[str, Tuple[int, int], Sequence[int], None]) -> Optional[Tuple[int, int]]:
    if shard is None:
        return None
    if isinstance(shard, str):
        k, sep, n = shard.partition("/")
        try:
            if not sep:
                raise ValueError
            return (int(k.strip()), int(n.strip()))
        except ValueError:
            raise ValueError(f"--shard: `{shard}` is not K/N with 1 <= K <= N") from None
    k, n = shard
    return (int(k), int(n))


def sweep(
    path: PathLike,
    threads: Optional[int] = None,
    shard: Union[str, Tuple[int, int], None] = None,
    progress: Progress = False,
) -> Dict[str, np.ndarray]:
    """Runs a sweep file, as ``armctl sweep`` does, without writing files.

    Returns the columns of the CLI's ``runs.csv``, in its order: ``index``
    (int64), one float64 array per axis key, ``status`` and ``reason``
    (object arrays of ``str``: ``"ok"``, ``"diverged"`` or ``"invalid"``,
    and why), then every metric (float64; NaN for an invalid run).

    ``threads``: worker threads, 1 to 256 (default: all cores). ``shard``:
    ``"K/N"`` or ``(K, N)``, only the runs ``index % N == K - 1``, as
    ``--shard K/N``; the shards' rows together are the whole sweep's.
    ``progress``: ``True`` prints the runs done to stderr; a callable is
    called with (done, total). The GIL is released while the runs go on.
    """
    if progress is True:
        callback: Optional[Callable[..., Any]] = _sweep_progress()
    elif callable(progress):
        callback = progress
    else:
        callback = None
    if threads is not None and (isinstance(threads, bool) or not isinstance(threads, int)):
        raise ValueError(f"--threads: must be a whole number in [1, 256], not {threads!r}")
    columns = _sweep(os.fspath(path), threads, _parse_shard(shard), callback)
    if progress is True:
        sys.stderr.write("\n")
    out: Dict[str, np.ndarray] = {}
    for name, values in columns.items():
        if isinstance(values, list):
            array = np.empty(len(values), dtype=object)
            array[:] = values
            out[name] = array
        else:
            out[name] = values
    return out


def compare(
    path: ScenarioLike,
    controllers: Union[str, Iterable[str], None] = None,
) -> Dict[str, Dict[str, Any]]:
    """Runs a scenario with several controllers, as ``armctl compare`` does,
    without writing files.

    ``controllers``: names (a list, or a comma-separated string as
    ``--controllers``); default all of them, in ``armctl compare``'s order.
    Returns, per controller in the order given, a dict: ``velocity`` (where
    its velocity came from), ``status`` (``"completed"``, ``"diverged at
    ..."`` or ``"rejected: ..."``), ``metrics`` (metric name -> value, as in
    ``comparison.csv``; None if rejected) and ``run`` (a :class:`Run`; None
    if rejected).
    """
    if isinstance(controllers, str):
        names: Optional[list] = controllers.split(",")
    elif controllers is None:
        names = None
    else:
        names = list(controllers)
    return _compare(_as_scenario(path), names)
