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
"""

from __future__ import annotations

import io
import itertools
import os
import sys
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Iterable, Mapping, Optional, Sequence, Union

from . import _tdfalcon

Config = Union[str, Mapping[str, Any]]
"""A cell's configuration: TOML text as ``--config`` reads it, or a dict of the same shape."""

CURVE_COLUMNS = ["scheme", "run", "trial", "success_rate", "normalized_step", "nodes"]
"""The columns of ``curves.csv`` (the sweep's table adds ``cell`` in front)."""


def _ray():
    try:
        import ray
    except ImportError as e:  # pragma: no cover - depends on the install
        raise ImportError(
            "tdfalcon.sweep needs Ray: pip install 'tdfalcon[ray]'"
        ) from e
    return ray


def grid(base: Optional[Config] = None, **axes: Sequence[Any]) -> dict[str, dict]:
    """Cells of the Cartesian product of ``axes`` on top of ``base`` (a dict config, or None
    for the defaults). An axis is a dotted key of the configuration, e.g.
    ``grid({"preset": "paper"}, **{"agent.state.vigilance": [0.2, 0.5], "minefield.mines":
    [5, 10]})`` gives four cells named like ``agent.state.vigilance=0.2,minefield.mines=5``.
    """
    if base is not None and not isinstance(base, Mapping):
        raise TypeError("grid: base must be a dict config (or None)")
    for key, values in axes.items():
        if isinstance(values, (str, bytes)) or not isinstance(values, Iterable):
            raise TypeError(f"grid: axis `{key}` must be a list of values")
    keys = list(axes)
    cells: dict[str, dict] = {}
    for values in itertools.product(*(list(axes[k]) for k in keys)):
        cell = _deep_copy(base or {})
        for key, value in zip(keys, values):
            _set_dotted(cell, key, value)
        name = ",".join(f"{k}={v}" for k, v in zip(keys, values)) or "base"
        cells[name] = cell
    return cells


def _deep_copy(value):
    if isinstance(value, Mapping):
        return {k: _deep_copy(v) for k, v in value.items()}
    return value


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


def _folder_name(cell: str) -> str:
    """A cell name as one folder name (path separators replaced)."""
    return cell.replace(os.sep, "_").replace("/", "_") or "_"


def _run(config, scheme, run, trials, seed, before_run):
    """The body of one Ray task: one run of one scheme of one cell."""
    if before_run is not None:
        before_run(scheme, run)
    return _tdfalcon.minefield_run(config, scheme, run, trials=trials, seed=seed)


_CONFIG_KEYS = ("preset", "agent", "rules", "minefield", "experiment")


def _cells_of(cells) -> dict[str, Config]:
    """``{name: config}`` from a dict of cells, a list of configs, or one config."""
    if isinstance(cells, str):
        return {"cell": cells}
    if isinstance(cells, Mapping):
        if any(k in _CONFIG_KEYS for k in cells):
            return {"cell": cells}
        return {str(k): v for k, v in cells.items()}
    cells = list(cells)
    width = len(str(max(len(cells) - 1, 0)))
    return {f"cell{i:0{width}d}": c for i, c in enumerate(cells)}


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
      is not empty, unless ``force``).
    - ``address``: None starts Ray on this machine (``num_cpus`` workers, default all CPUs)
      unless Ray is already initialised; ``"auto"`` or ``"ray://HOST:PORT"`` joins a cluster.
    - ``max_retries``: how often a task whose worker died is run again.
    - ``progress``: a tqdm bar on stderr with cells done, runs per second and the ETA.
    - ``before_run(scheme, run)``: called in the worker before each run (for logging, or to
      test failures).

    Runs are collected in (cell, scheme, run) order whatever order they finish in.
    """
    ray = _ray()
    cells = _cells_of(cells)
    if not cells:
        raise ValueError("sweep: no cell to run")
    override = {"schemes": list(schemes) if schemes is not None else None,
                "runs": runs, "trials": trials, "seed": seed}
    settings = {}
    for name, config in cells.items():
        try:
            settings[name] = _tdfalcon.minefield_experiment(config, **override)
        except ValueError as e:
            raise ValueError(f"cell {name}: {e}") from None
    if out is not None and not force:
        for name in cells:
            folder = os.path.join(os.fspath(out), _folder_name(name))
            if os.path.isdir(folder) and os.listdir(folder):
                raise FileExistsError(
                    f"sweep: the output folder {folder} exists and is not empty; "
                    "give force=True to write the reports into it, or another out"
                )
    if not ray.is_initialized():
        if address is None:
            # "local": a new Ray on this machine, never a cluster that someone else started
            # here (which a bare ray.init() would join).
            ray.init(address="local", num_cpus=num_cpus, include_dashboard=False,
                     log_to_driver=False)
        else:
            ray.init(address=address, log_to_driver=False)
    task = ray.remote(num_cpus=1, max_retries=max_retries, retry_exceptions=False)(_run)
    jobs = [
        (name, scheme, run)
        for name in cells
        for scheme in settings[name]["schemes"]
        for run in range(settings[name]["runs"])
    ]
    start = time.perf_counter()
    refs = {}
    for name, scheme, run in jobs:
        s = settings[name]
        ref = task.remote(cells[name], scheme, run, s["trials"], s["seed"], before_run)
        refs[ref] = (name, scheme, run)
    results: dict[tuple, dict] = {}
    left_in_cell = {name: 0 for name in cells}
    for name, _, _ in jobs:
        left_in_cell[name] += 1
    bar = _progress_bar(len(jobs), len(cells), progress)
    pending = list(refs)
    cells_done = 0
    try:
        while pending:
            ready, pending = ray.wait(pending, num_returns=1)
            for ref in ready:
                key = refs[ref]
                results[key] = ray.get(ref)
                left_in_cell[key[0]] -= 1
                if left_in_cell[key[0]] == 0:
                    cells_done += 1
                if bar is not None:
                    bar.set_postfix_str(f"cells {cells_done}/{len(cells)}", refresh=False)
                    bar.update(1)
    finally:
        if bar is not None:
            bar.close()
    wall_time = time.perf_counter() - start
    per_cell = {name: [] for name in cells}
    for key in jobs:
        per_cell[key[0]].append(results[key])
    workers = int(ray.cluster_resources().get("CPU", 0))
    result = SweepResult(dict(cells), settings, per_cell, wall_time, workers)
    if out is not None:
        result.write(out)
    return result


def _progress_bar(total_runs: int, total_cells: int, show: bool):
    if not show:
        return None
    from tqdm.auto import tqdm

    return tqdm(total=total_runs, unit="run", desc="sweep", postfix=f"cells 0/{total_cells}")
