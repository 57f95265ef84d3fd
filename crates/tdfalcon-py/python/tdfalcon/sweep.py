"""Sweeps of the minefield experiment on Ray: many configurations ("cells"), each run the way
``tdfalcon experiment --config CELL.toml`` runs it, one Ray task per (cell, scheme, run).

Each task calls the command's own Rust code (``ExperimentSpec::run_one`` through
:func:`tdfalcon._tdfalcon.minefield_run`), so a run's curve is byte-identical to the same run
of ``tdfalcon experiment`` with the same configuration and seed, whatever the number of
workers or machines: a run's seeds come from the experiment seed and the run index alone.
``curves.csv``, ``summary.csv``, the plots and ``report.md`` of every cell are written by the
command's report code too.

Ray is an optional extra (``pip install tdfalcon[ray]``). By default the sweep starts Ray on
this machine (``ray.init()``, one worker per CPU); ``address="auto"`` joins the cluster
started with ``ray start`` on this machine, ``address="ray://HOST:10001"`` a remote one. A task
whose worker dies (killed, out of memory, a lost node) is run again (``max_retries``), so the
sweep still returns every run.

>>> from tdfalcon.sweep import grid, sweep
>>> cells = grid({"preset": "paper"}, **{"agent.state.vigilance": [0.2, 0.5]})
>>> result = sweep(cells, runs=4, trials=600, out="results/vigilance")  # doctest: +SKIP
>>> result.curves.groupby(["cell", "scheme", "trial"]).success_rate.mean()  # doctest: +SKIP

:func:`gym_sweep` does the same for any Gymnasium task: one Ray task per (cell, run), each
:func:`tdfalcon.train` on the environment with the cell's schema, rules and agent settings,
its seed from the sweep seed and the run index alone; the result is a table of every training
episode and every greedy evaluation, and a summary per cell.
"""

from __future__ import annotations

import io
import itertools
import numbers
import os
import sys
from dataclasses import dataclass, field
from typing import Any, Callable, Iterable, Mapping, Optional, Sequence, Union

from . import _tdfalcon
from ._sweep_ray import (
    SweepOutputError,
    _cells_of,
    _check_out_folders,
    _check_run_options,
    _deep_copy,
    _folder_name,
    _ray,
    _run_tasks,
    _start_ray,
    _write_or_keep,
)

Config = Union[str, Mapping[str, Any]]
"""A cell's configuration: TOML text as ``--config`` reads it, or a dict of the same shape."""

CURVE_COLUMNS = ["scheme", "run", "trial", "success_rate", "normalized_step", "nodes"]
"""The columns of ``curves.csv`` (the sweep's table adds ``cell`` in front)."""


def grid(
    base: Optional[Config] = None, **axes: Union[Sequence[Any], Mapping[str, Any]]
) -> dict[str, dict]:
    """Cells of the Cartesian product of ``axes`` on top of ``base`` (a dict config, or None
    for the defaults). An axis is a dotted key of the configuration, e.g.
    ``grid({"preset": "paper"}, **{"agent.state.vigilance": [0.2, 0.5], "minefield.mines":
    [5, 10]})`` gives four cells named like ``agent.state.vigilance=0.2,minefield.mines=5``.
    An axis given as a dict ``{label: value}`` names its values by the labels (for values
    with no short text, such as rule sets: ``rules={"none": None, "p1": P1_TEXT}`` gives
    cells ``rules=none`` and ``rules=p1``).
    """
    if base is not None and not isinstance(base, Mapping):
        raise TypeError("grid: base must be a dict config (or None)")
    labelled: dict[str, list[tuple[str, Any]]] = {}
    for key, values in axes.items():
        if isinstance(values, Mapping):
            labelled[key] = [(str(label), value) for label, value in values.items()]
        elif isinstance(values, (str, bytes)) or not isinstance(values, Iterable):
            raise TypeError(f"grid: axis `{key}` must be a list of values or a dict {{label: value}}")
        else:
            labelled[key] = [(str(value), value) for value in values]
    keys = list(axes)
    cells: dict[str, dict] = {}
    for choice in itertools.product(*(labelled[k] for k in keys)):
        cell = _deep_copy(base or {})
        for key, (_, value) in zip(keys, choice):
            _set_dotted(cell, key, value)
        name = ",".join(f"{k}={label}" for k, (label, _) in zip(keys, choice)) or "base"
        cells[name] = cell
    return cells


def _set_dotted(config: dict, key: str, value) -> None:
    parts = key.split(".")
    node = config
    for i, part in enumerate(parts[:-1]):
        node = node.setdefault(part, {})
        if not isinstance(node, dict):
            raise ValueError(f"grid: `{'.'.join(parts[: i + 1])}` is not a table in the base")
    node[parts[-1]] = value


@dataclass
class SweepResult:
    """What :func:`sweep` returns."""

    cells: dict[str, Config]
    """The cells, in order."""
    settings: dict[str, dict]
    """Per cell, the resolved ``schemes``, ``runs``, ``trials``, ``seed``, ``checkpoint``."""
    runs: dict[str, list[dict]]
    """Per cell, its runs in (scheme, run) order as :func:`_tdfalcon.minefield_run` returns them."""
    wall_time: float
    """Seconds from the first task submitted to the last result."""
    workers: int
    """CPUs of the Ray cluster the sweep ran on."""
    _frames: dict = field(default_factory=dict, repr=False)

    def curves_csv(self, cell: str) -> str:
        """The cell's ``curves.csv`` text, as ``tdfalcon experiment`` writes it."""
        return _tdfalcon.minefield_curves_csv(self.runs[cell])

    def summary_csv(self, cell: str) -> str:
        """The cell's ``summary.csv`` text, as ``tdfalcon experiment`` writes it."""
        return _tdfalcon.minefield_summary_csv(self.runs[cell])

    @property
    def curves(self):
        """All checkpoints of all runs: a DataFrame with ``cell`` and the columns of
        ``curves.csv`` (``normalized_step`` is NaN for a window without a success)."""
        if "curves" not in self._frames:
            self._frames["curves"] = self._table(self.curves_csv)
        return self._frames["curves"]

    @property
    def summary(self):
        """Per cell, scheme and checkpoint: ``summary.csv``'s columns, with ``cell``."""
        if "summary" not in self._frames:
            self._frames["summary"] = self._table(self.summary_csv)
        return self._frames["summary"]

    def _table(self, text_of: Callable[[str], str]):
        import pandas as pd

        frames = []
        for cell in self.cells:
            frame = pd.read_csv(io.StringIO(text_of(cell)))
            frame.insert(0, "cell", cell)
            frames.append(frame)
        return pd.concat(frames, ignore_index=True)

    def write(self, out: Union[str, os.PathLike], *, command: Optional[str] = None) -> None:
        """Write every cell's report (``curves.csv``, ``summary.csv``, ``success.svg``,
        ``steps.svg``, ``nodes.svg``, ``report.md``) into ``out/CELL/``."""
        command = command or " ".join(["python"] + sys.argv)
        for cell, config in self.cells.items():
            s = self.settings[cell]
            _tdfalcon.minefield_report(
                config,
                self.runs[cell],
                os.path.join(os.fspath(out), _folder_name(cell)),
                command=command,
                wall_time=self.wall_time,
                workers=self.workers,
                settings={k: s[k] for k in ("schemes", "runs", "trials", "seed")},
            )


def _run(config, scheme, run, trials, seed, before_run):
    """The body of one Ray task: one run of one scheme of one cell."""
    if before_run is not None:
        before_run(scheme, run)
    return _tdfalcon.minefield_run(config, scheme, run, trials=trials, seed=seed)


def sweep(
    cells: Union[Mapping[str, Config], Sequence[Config], Config],
    *,
    schemes: Optional[Sequence[str]] = None,
    runs: Optional[int] = None,
    trials: Optional[int] = None,
    seed: Optional[int] = None,
    out: Optional[Union[str, os.PathLike]] = None,
    force: bool = False,
    address: Optional[str] = None,
    num_cpus: Optional[int] = None,
    max_retries: int = 3,
    progress: bool = True,
    before_run: Optional[Callable[[str, int], None]] = None,
) -> SweepResult:
    """Run every (cell, scheme, run) as one Ray task and gather the curves.

    - ``cells``: ``{name: config}``, a list of configs (named ``cell0``, ``cell1``...), or one
      config; a config is TOML text or a dict (``{"preset": "paper", "agent": {...}}``), the
      same as ``tdfalcon experiment --config`` takes. :func:`grid` builds a product.
    - ``schemes``, ``runs``, ``trials``, ``seed``: win over every cell's ``[experiment]``
      table, as the command's flags do.
    - ``out``: write each cell's report into ``out/CELL/`` (refused when that folder exists and
      is not empty, unless ``force``). ``out`` is checked, and made, before any task runs; a
      cell's folder is its name with ``%``, ``/`` and ``\\`` written as ``%25``, ``%2F``,
      ``%5C``, so distinct cells never share one. When writing fails after the runs, a
      :class:`SweepOutputError` (an ``OSError``) carries the whole result in ``.result``.
    - ``address``: None starts Ray on this machine (``num_cpus`` workers, default all CPUs)
      unless Ray is already initialised; ``"auto"`` or ``"ray://HOST:PORT"`` joins a cluster.
    - ``max_retries``: how often a task whose worker died is run again.
    - ``progress``: a tqdm bar on stderr with cells done, runs per second and the ETA.
    - ``before_run(scheme, run)``: called in the worker before each run (for logging, or to
      test failures).

    Runs are collected in (cell, scheme, run) order whatever order they finish in.
    """
    _ray()
    _check_run_options("sweep", force=force, address=address, num_cpus=num_cpus,
                       max_retries=max_retries, progress=progress, before_run=before_run)
    cells = _cells_of(cells)
    if not cells:
        raise ValueError("sweep: no cell to run")
    if schemes is not None and (isinstance(schemes, (str, bytes)) or not isinstance(schemes, Iterable)):
        raise TypeError(f"sweep: schemes must be a list of scheme names, got {schemes!r}")
    for name, value in (("runs", runs), ("trials", trials), ("seed", seed)):
        if value is not None and (isinstance(value, bool) or not isinstance(value, numbers.Integral)):
            raise TypeError(f"sweep: {name} must be an integer or None, got {value!r}")
    override = {"schemes": list(schemes) if schemes is not None else None,
                "runs": runs, "trials": trials, "seed": seed}
    settings = {}
    for name, config in cells.items():
        try:
            settings[name] = _tdfalcon.minefield_experiment(config, **override)
        except ValueError as e:
            raise ValueError(f"cell {name}: {e}") from None
    _check_out_folders(out, cells, force, "sweep")
    ray = _start_ray(address, num_cpus)
    tasks = {
        (name, scheme, run): (cells[name], scheme, run, settings[name]["trials"],
                              settings[name]["seed"], before_run)
        for name in cells
        for scheme in settings[name]["schemes"]
        for run in range(settings[name]["runs"])
    }
    results, wall_time = _run_tasks(ray, _run, tasks, max_retries=max_retries, progress=progress)
    per_cell = {name: [] for name in cells}
    for key in tasks:
        per_cell[key[0]].append(results[key])
    workers = int(ray.cluster_resources().get("CPU", 0))
    result = SweepResult(dict(cells), settings, per_cell, wall_time, workers)
    if out is not None:
        _write_or_keep(result, out, "sweep")
    return result


# The Gymnasium sweep lives in its own module; its names are this one's.
from ._gym_sweep import (  # noqa: E402
    GYM_CELL_KEYS,
    GYM_TRAIN_KEYS,
    EnvSpec,
    GymSweepResult,
    RUN_COLUMNS,
    gym_sweep,
)

__all__ = [
    "CURVE_COLUMNS",
    "Config",
    "EnvSpec",
    "GYM_CELL_KEYS",
    "GYM_TRAIN_KEYS",
    "GymSweepResult",
    "RUN_COLUMNS",
    "SweepOutputError",
    "SweepResult",
    "grid",
    "gym_sweep",
    "sweep",
]
