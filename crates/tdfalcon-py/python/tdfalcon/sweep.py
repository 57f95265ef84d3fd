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

import collections
import functools
import io
import itertools
import json
import numbers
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
    """A cell name as one folder name: ``%``, path separators and NUL written as ``%XX``
    (and the names ``""``, ``.``, ``..`` in full), so that distinct cells never share a
    folder (``a/b`` is ``a%2Fb``, ``a_b`` stays ``a_b``)."""
    special = {"%", "/", "\\", "\0", os.sep}
    name = "".join(f"%{ord(c):02X}" if c in special else c for c in cell)
    if name in ("", ".", ".."):
        name = "".join(f"%{ord(c):02X}" for c in name) or "%"
    return name


class SweepOutputError(OSError):
    """Writing a sweep's reports failed after every task ran: :attr:`result` holds the
    results (write them elsewhere with ``error.result.write(other_folder)``)."""

    def __init__(self, message: str, result: Any) -> None:
        super().__init__(message)
        self.result = result


def _write_or_keep(result, out, who: str):
    """``result.write(out)``; when that fails, a :class:`SweepOutputError` carrying the
    result, so that nothing computed is lost."""
    try:
        result.write(out)
    except Exception as e:
        raise SweepOutputError(
            f"{who}: writing the reports into {os.fspath(out)} failed ({type(e).__name__}: {e}); "
            "every run finished: the results are in this error's `result` "
            "(error.result.write(another_folder) writes them)", result) from e
    return result


def _run(config, scheme, run, trials, seed, before_run):
    """The body of one Ray task: one run of one scheme of one cell."""
    if before_run is not None:
        before_run(scheme, run)
    return _tdfalcon.minefield_run(config, scheme, run, trials=trials, seed=seed)


_CONFIG_KEYS = ("preset", "agent", "rules", "minefield", "experiment")


def _cells_of(cells, config_keys: Sequence[str] = _CONFIG_KEYS) -> dict[str, Any]:
    """``{name: config}`` from a dict of cells, a list of configs, or one config (TOML text,
    or a dict whose keys are all among ``config_keys``; so cells may be named like a key,
    ``{"no-rules": ..., "rules": ...}``, as long as one is not)."""
    if isinstance(cells, str):
        return {"cell": cells}
    if isinstance(cells, Mapping):
        if cells and all(k in config_keys for k in cells):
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


def _check_out_folders(out, names: Iterable[str], force: bool, who: str) -> None:
    """Before any task runs: ``out`` is (or is made as) a folder this process can write in,
    no cell's folder is a file, and (unless ``force``) none holds anything."""
    if out is None:
        return
    if not isinstance(out, (str, os.PathLike)):
        raise TypeError(f"{who}: out must be a path (str or os.PathLike) or None, got {type(out).__name__}")
    out = os.fspath(out)
    if os.path.exists(out) and not os.path.isdir(out):
        raise FileExistsError(f"{who}: the output folder {out} exists and is not a folder; give another out")
    try:
        os.makedirs(out, exist_ok=True)
    except OSError as e:
        raise type(e)(e.errno, f"{who}: cannot make the output folder {out}: {e.strerror}") from None
    if not os.access(out, os.W_OK | os.X_OK):
        raise PermissionError(f"{who}: cannot write into the output folder {out}")
    for name in names:
        folder = os.path.join(out, _folder_name(name))
        if os.path.exists(folder) and not os.path.isdir(folder):
            raise FileExistsError(f"{who}: the output folder {folder} of cell {name!r} exists and is not a folder")
        if not force and os.path.isdir(folder) and os.listdir(folder):
            raise FileExistsError(
                f"{who}: the output folder {folder} exists and is not empty; "
                "give force=True to write the reports into it, or another out"
            )


def _check_run_options(who: str, *, force, address, num_cpus, max_retries, progress, before_run) -> None:
    """The options :func:`sweep` and :func:`gym_sweep` share, checked before Ray starts."""
    for name, value in (("force", force), ("progress", progress)):
        if not isinstance(value, bool):
            raise TypeError(f"{who}: {name} must be a bool, got {value!r}")
    if address is not None and not isinstance(address, str):
        raise TypeError(f"{who}: address must be a string or None, got {address!r}")
    for name, value, minimum in (("num_cpus", num_cpus, 1), ("max_retries", max_retries, 0)):
        if value is None and name == "num_cpus":
            continue
        if isinstance(value, bool) or not isinstance(value, numbers.Integral):
            raise TypeError(f"{who}: {name} must be an integer, got {value!r}")
        if value < minimum:
            raise ValueError(f"{who}: {name} = {value} must be an integer >= {minimum}")
    if before_run is not None and not callable(before_run):
        raise TypeError(f"{who}: before_run must be callable or None, got {before_run!r}")


def _start_ray(address: Optional[str], num_cpus: Optional[int]):
    """Ray, initialised as the sweeps' ``address`` / ``num_cpus`` say unless it already is."""
    ray = _ray()
    if not ray.is_initialized():
        if address is None:
            # "local": a new Ray on this machine, never a cluster that someone else started
            # here (which a bare ray.init() would join).
            ray.init(address="local", num_cpus=num_cpus, include_dashboard=False,
                     log_to_driver=False)
        else:
            ray.init(address=address, log_to_driver=False)
    return ray


def _run_tasks(ray, body: Callable, tasks: Mapping[tuple, tuple], *, max_retries: int,
               progress: bool) -> tuple[dict, float]:
    """``body(*args)`` for every ``key: args`` of ``tasks`` as one Ray task (1 CPU each, run
    again up to ``max_retries`` times when its worker dies), and ``({key: result}, seconds
    from the first task submitted to the last result)``. Ctrl-C cancels the tasks not done. ``key[0]`` is the task's cell, for
    the progress bar's count of cells done."""
    remote = ray.remote(num_cpus=1, max_retries=max_retries, retry_exceptions=False)(body)
    start = time.perf_counter()
    refs = {remote.remote(*args): key for key, args in tasks.items()}
    left_in_cell = collections.Counter(key[0] for key in tasks)
    bar = _progress_bar(len(tasks), len(left_in_cell), progress)
    results: dict[tuple, Any] = {}
    pending = list(refs)
    cells_done = 0
    try:
        while pending:
            # With a timeout, so that Ctrl-C is noticed within a second however long a task runs.
            ready, pending = ray.wait(pending, num_returns=1, timeout=0.5)
            for ref in ready:
                key = refs[ref]
                results[key] = ray.get(ref)
                left_in_cell[key[0]] -= 1
                if left_in_cell[key[0]] == 0:
                    cells_done += 1
                if bar is not None:
                    bar.set_postfix_str(f"cells {cells_done}/{len(left_in_cell)}", refresh=False)
                    bar.update(1)
    except KeyboardInterrupt:
        # Ctrl-C: stop the tasks still running or queued, rather than leave them to the cluster.
        for ref in pending:
            try:
                ray.cancel(ref, force=True)
            except Exception:  # already finished, or a cluster that refuses: nothing to stop
                pass
        raise
    finally:
        if bar is not None:
            bar.close()
    return results, time.perf_counter() - start


def _progress_bar(total_runs: int, total_cells: int, show: bool):
    if not show:
        return None
    from tqdm.auto import tqdm

    return tqdm(total=total_runs, unit="run", desc="sweep", postfix=f"cells 0/{total_cells}")


# ---------------------------------------------------------------------------------------------
# Sweeps of any Gymnasium task

GYM_CELL_KEYS = ("env", "observation", "preset", "agent", "rules", "reward_scaling", "train")
"""The keys of a Gymnasium sweep's cell (see :func:`gym_sweep`)."""

GYM_TRAIN_KEYS = ("runs", "episodes", "eval_every", "eval_episodes", "max_env_steps", "seed")
"""The keys of a cell's ``train`` table, which :func:`gym_sweep`'s keywords of the same names win over."""

EnvSpec = Union[str, Callable[..., Any]]
"""A Gymnasium environment id (``"CartPole-v1"``) or a picklable factory returning an env."""


_BAD_INPUT = (TypeError, ValueError, OSError)
"""The errors of bad input, which the Gymnasium sweep's checks prefix with where they arose."""


def _prefixed(error: BaseException, where: str) -> BaseException:
    """``error`` with ``where`` in front of its message, its type and data kept (a
    :class:`tdfalcon.RulesError` keeps ``errors``, a ``FileNotFoundError`` stays one)."""
    if isinstance(error, OSError) and error.strerror is not None:
        error.strerror = f"{where}: {error.strerror}"   # what an OSError's message is made of
    else:
        error.args = (f"{where}: {error}",)
    return error


def _stage(what: str, make: Callable, *args, **kwargs):
    """``make(*args, **kwargs)``, with ``what`` in front of the message of a bad-input error."""
    try:
        return make(*args, **kwargs)
    except _BAD_INPUT as e:
        raise _prefixed(e, what)


def _gym_setup(env: EnvSpec, config: Mapping[str, Any], seed: int):
    """The environment (as a :class:`tdfalcon.FalconObservation`) and the agent, rules
    inserted, of one run of a cell: what every task builds, and what the driver builds once
    per cell to check it before any task runs."""
    import gymnasium as gym

    from .spaces import FalconObservation
    from .training import agent_for

    make = functools.partial(gym.make, env) if isinstance(env, str) else env
    made = _stage("env", make, **dict(config.get("env") or {}))
    observation = dict(config.get("observation") or {})
    if isinstance(made, FalconObservation):
        if observation:
            raise ValueError("observation: the factory's environment is already a "
                             "FalconObservation; give its settings to the factory")
        wrapped = made
    else:
        wrapped = _stage("observation", FalconObservation, made, **observation)
    agent = _stage("agent", agent_for, wrapped, config.get("preset", "default"), seed=seed,
                   **dict(config.get("agent") or {}))
    if config.get("rules") is not None:
        _stage("rules", agent.insert_rules, config["rules"], schema=wrapped.schema)
    return wrapped, agent


def _check_train(settings: Mapping[str, Any], prefix: str = "") -> None:
    """The training settings given (None: not given) are integers in range; an error names
    the setting as ``prefix + key``."""
    for key, minimum in (("runs", 1), ("episodes", 1), ("eval_every", 1), ("eval_episodes", 0),
                         ("max_env_steps", 1), ("seed", 0)):
        value = settings.get(key)
        if value is None:
            continue
        if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < minimum:
            kind = "a positive integer" if minimum == 1 else f"an integer >= {minimum}"
            raise ValueError(f"{prefix}{key} must be {kind}, got {value!r}")
    if settings.get("seed") is not None and settings["seed"] >= 2**64:
        raise ValueError(f"{prefix}seed must be below 2**64, got {settings['seed']}")


def _gym_settings(config: Mapping[str, Any], overrides: Mapping[str, Any]) -> dict:
    """A cell's resolved training settings (the sweep's keywords over the cell's ``train``
    table over the defaults), checked, and its run seeds."""
    table = config.get("train") or {}
    if not isinstance(table, Mapping):
        raise TypeError(f"train: expected a table of {', '.join(GYM_TRAIN_KEYS)}, got {table!r}")
    unknown = sorted(set(table) - set(GYM_TRAIN_KEYS))
    if unknown:
        raise ValueError(f"train: unknown key `{unknown[0]}` (expected one of {', '.join(GYM_TRAIN_KEYS)})")
    _check_train(table, prefix="train.")   # the sweep's keywords are checked by gym_sweep
    s = {"runs": None, "episodes": None, "eval_every": None, "eval_episodes": 10,
         "max_env_steps": None, "seed": 0}
    s.update({k: int(v) for k, v in table.items() if v is not None})
    s.update({k: int(v) for k, v in overrides.items() if v is not None})
    for key in ("runs", "episodes"):
        if s[key] is None:
            raise ValueError(f"give {key}= to gym_sweep (or the cell's train.{key})")
    s["run_seeds"] = [_tdfalcon.sweep_run_seed(s["seed"], r) for r in range(s["runs"])]
    return s


def _check_gym_cell(env: EnvSpec, config: Any) -> dict:
    """The cell's config, checked (its keys, and an environment and agent built from it once),
    with a rule file read into its text so that a worker on another machine needs no file."""
    from .rewards import RewardScaling

    if not isinstance(config, Mapping):
        raise TypeError(f"a cell is a dict with keys among {', '.join(GYM_CELL_KEYS)}, got {config!r}")
    unknown = sorted(set(config) - set(GYM_CELL_KEYS))
    if unknown:
        raise ValueError(f"unknown key `{unknown[0]}` (expected one of {', '.join(GYM_CELL_KEYS)})")
    for key in ("env", "observation", "agent"):
        if config.get(key) is not None and not isinstance(config[key], Mapping):
            raise TypeError(f"{key}: expected a dict of keyword arguments, got {config[key]!r}")
    scaling = config.get("reward_scaling")
    if scaling is not None and not isinstance(scaling, RewardScaling):
        raise TypeError(f"reward_scaling: expected a tdfalcon.rewards scaling or None, got {scaling!r}")
    config = _deep_copy(config)
    if isinstance(config.get("rules"), os.PathLike):
        config["rules"] = _stage("rules", _read_text, config["rules"])
    wrapped, _ = _gym_setup(env, config, seed=0)
    wrapped.close()
    return config


def _read_text(path: os.PathLike) -> str:
    with open(path, encoding="utf-8") as f:
        return f.read()


def _check_env(env: Any) -> None:
    if isinstance(env, str):
        import gymnasium as gym

        try:
            gym.spec(env)
        except gym.error.Error as e:
            raise ValueError(f"gym_sweep: unknown environment id `{env}`: {e}") from None
    elif not callable(env):
        raise TypeError(f"gym_sweep: env must be a Gymnasium id or a factory, got {env!r}")


def _gym_run(env: EnvSpec, config: Mapping[str, Any], cell: str, run: int, seed: int,
             settings: Mapping[str, Any], before_run):
    """The body of one Ray task: run ``run`` of a cell, :func:`tdfalcon.train` with its seed."""
    from .training import train

    if before_run is not None:
        before_run(cell, run)
    wrapped, agent = _gym_setup(env, config, seed)
    start = time.perf_counter()
    try:
        history = train(agent, wrapped, settings["episodes"], eval_every=settings["eval_every"],
                        eval_episodes=settings["eval_episodes"],
                        reward_scaling=config.get("reward_scaling"), seed=seed,
                        max_env_steps=settings["max_env_steps"], progress=False)
    finally:
        wrapped.close()
    return {"episodes": history.episodes, "evaluations": history.evaluations,
            "seconds": time.perf_counter() - start}


RUN_COLUMNS = ["cell", "run", "seed"]
"""The columns :class:`GymSweepResult`'s tables put in front of :class:`tdfalcon.History`'s."""


@dataclass
class GymSweepResult:
    """What :func:`gym_sweep` returns. Its tables depend on the sweep seed and the cells only,
    never on the number of workers (wall times are kept apart, in :attr:`runs`)."""

    env: str
    """The environment: its id, or the factory's qualified name."""
    cells: dict[str, dict]
    """The cells, in order (rule files read into their text)."""
    settings: dict[str, dict]
    """Per cell, the resolved ``runs``, ``episodes``, ``eval_every``, ``eval_episodes``,
    ``max_env_steps``, ``seed`` and ``run_seeds`` (run ``r``'s seed, 0-based)."""
    runs: dict[str, list[dict]]
    """Per cell, its runs in order: ``{"episodes", "evaluations"}`` (the records of
    :class:`tdfalcon.History`) and ``seconds`` (the run's wall time)."""
    wall_time: float
    """Seconds from the first task submitted to the last result."""
    workers: int
    """CPUs of the Ray cluster the sweep ran on."""
    _frames: dict = field(default_factory=dict, repr=False)

    def history(self, cell: str, run: int):
        """Run ``run`` (1-based, as in the tables) of ``cell`` as a :class:`tdfalcon.History`."""
        from .training import History

        record = self.runs[cell][run - 1]
        return History(list(record["episodes"]), list(record["evaluations"]))

    def _table(self, kind: str):
        if kind not in self._frames:
            import pandas as pd

            frames = []
            for cell in self.cells:
                for run in range(1, len(self.runs[cell]) + 1):
                    history = self.history(cell, run)
                    frame = history.to_frame() if kind == "episodes" else history.eval_frame()
                    frame = frame.drop(columns=["seconds"], errors="ignore")
                    for i, (column, value) in enumerate(zip(
                            RUN_COLUMNS, (cell, run, self.settings[cell]["run_seeds"][run - 1]))):
                        frame.insert(i, column, value)
                    frames.append(frame)
            self._frames[kind] = pd.concat(frames, ignore_index=True)
        return self._frames[kind]

    @property
    def episodes(self):
        """Every training episode of every run: ``cell``, ``run`` (1-based), ``seed``, then the
        columns of :meth:`tdfalcon.History.to_frame` but ``seconds`` (``episode``,
        ``env_steps``, ``return``, ``length``, ``success``, ``terminated``, ``truncated``,
        ``nodes``, ``epsilon``, ``clipped``)."""
        return self._table("episodes")

    @property
    def evaluations(self):
        """Every greedy evaluation: ``cell``, ``run``, ``seed``, then the columns of
        :meth:`tdfalcon.History.eval_frame` (``episode``, ``env_steps``, ``mean_return``,
        ``std_return``, ``mean_length``, ``success_rate``, ``nodes``, ``no_node_steps``)."""
        return self._table("evaluations")

    @property
    def summary(self):
        """One row per cell, over its runs: ``runs``; ``episodes`` and ``env_steps`` (mean per
        run); ``train_return`` (mean raw return of all training episodes); ``final_return``
        and ``final_return_sd`` (mean and standard deviation over runs of the last
        evaluation's mean return), ``final_length``, ``final_success_rate`` (NaN when the
        environment reports no success); ``nodes`` (mean final node count)."""
        if "summary" not in self._frames:
            import pandas as pd

            episodes, evaluations = self.episodes, self.evaluations
            last_episode = episodes.groupby(["cell", "run"], sort=False).tail(1)
            last_eval = (evaluations.groupby(["cell", "run"], sort=False).tail(1)
                         if len(evaluations) else evaluations)
            rows = []
            for cell in self.cells:
                ep = last_episode[last_episode.cell == cell]
                ev = last_eval[last_eval.cell == cell] if len(last_eval) else None
                final = ev.mean_return if ev is not None else pd.Series(dtype=float)
                rows.append({
                    "cell": cell,
                    "runs": len(self.runs[cell]),
                    "episodes": ep.episode.mean(),
                    "env_steps": ep.env_steps.mean(),
                    "train_return": episodes[episodes.cell == cell]["return"].mean(),
                    "final_return": final.mean(),
                    "final_return_sd": final.std(),
                    "final_length": ev.mean_length.mean() if ev is not None else float("nan"),
                    "final_success_rate": (pd.to_numeric(ev.success_rate).mean()
                                           if ev is not None else float("nan")),
                    "nodes": ep.nodes.mean(),
                })
            self._frames["summary"] = pd.DataFrame.from_records(rows)
        return self._frames["summary"]

    def write(self, out: Union[str, os.PathLike], *, command: Optional[str] = None) -> None:
        """Write every cell's ``episodes.csv``, ``evaluations.csv``, ``summary.csv`` (the
        tables' rows of that cell, without the ``cell`` column) and ``report.md`` (the cell,
        its settings and run seeds, the summary, each run's final evaluation, the command, the
        wall time and workers) into ``out/CELL/``."""
        command = command or " ".join(["python"] + sys.argv)
        for cell in self.cells:
            folder = os.path.join(os.fspath(out), _folder_name(cell))
            os.makedirs(folder, exist_ok=True)
            for name, table in (("episodes", self.episodes), ("evaluations", self.evaluations),
                                ("summary", self.summary)):
                rows = table[table.cell == cell].drop(columns="cell")
                rows.to_csv(os.path.join(folder, f"{name}.csv"), index=False)
            with open(os.path.join(folder, "report.md"), "w", encoding="utf-8") as f:
                f.write(self._report(cell, command))

    def _report(self, cell: str, command: str) -> str:
        s = self.settings[cell]
        summary = self.summary[self.summary.cell == cell].iloc[0]
        evaluations = self.evaluations
        lines = [
            f"# TD-FALCON on {self.env}: sweep cell `{cell}`",
            "",
            f"tdfalcon {_tdfalcon.__version__} · {s['runs']} runs · up to {s['episodes']} "
            f"training episodes per run"
            + (f" or {s['max_env_steps']} environment steps" if s["max_env_steps"] else "")
            + f" · wall time {self.wall_time:.1f} s (the whole sweep) on {self.workers} Ray workers",
            "",
            f"Command: `{command}`",
            "",
            "## Cell",
            "",
            *_cell_lines(self.cells[cell]),
            "",
            f"Evaluation: {s['eval_episodes']} greedy episodes "
            + (f"every {s['eval_every']} training episodes and at the end"
               if s["eval_every"] else "at the end")
            + f". Sweep seed {s['seed']}; run seeds (`tdfalcon._tdfalcon.sweep_run_seed(seed, "
            f"run - 1)`): {', '.join(str(x) for x in s['run_seeds'])}.",
            "",
            "## Summary over runs",
            "",
            "| runs | episodes | env steps | training return | final greedy return (mean ± sd) "
            "| final length | final success rate | nodes |",
            "|---|---|---|---|---|---|---|---|",
            f"| {summary.runs} | {summary.episodes:.1f} | {summary.env_steps:.1f} | "
            f"{_number(summary.train_return, 3)} | {_number(summary.final_return, 3)} ± "
            f"{_number(summary.final_return_sd, 3)} | {_number(summary.final_length, 1)} | "
            f"{_number(summary.final_success_rate, 3)} | {summary.nodes:.1f} |",
            "",
            "## Runs",
            "",
            "| run | seed | episodes | env steps | final greedy return | nodes | seconds |",
            "|---|---|---|---|---|---|---|",
        ]
        for run, record in enumerate(self.runs[cell], start=1):
            last = record["episodes"][-1]
            ev = evaluations[(evaluations.cell == cell) & (evaluations.run == run)]
            final = f"{ev.mean_return.iloc[-1]:.3f}" if len(ev) else "–"
            lines.append(f"| {run} | {s['run_seeds'][run - 1]} | {last['episode']} | "
                         f"{last['env_steps']} | {final} | {last['nodes']} | {record['seconds']:.2f} |")
        return "\n".join(lines) + "\n"


def _number(value: float, digits: int) -> str:
    """A report's number, "–" for NaN (no evaluation, no success reported, one run's sd)."""
    return "–" if value != value else f"{value:.{digits}f}"


def _cell_lines(config: Mapping[str, Any]) -> list[str]:
    """A cell's settings for its report: one line per key (JSON; objects by their repr), the
    rules as a block."""
    lines = []
    for key, value in config.items():
        if key == "rules" and isinstance(value, str):
            lines += ["- `rules`:", "", "```text", value.rstrip("\n"), "```", ""]
        else:
            lines.append(f"- `{key}`: `{json.dumps(value, default=repr)}`")
    while lines and not lines[-1]:
        lines.pop()
    return lines or ["(the defaults)"]


def _env_name(env: EnvSpec) -> str:
    if isinstance(env, str):
        return env
    return f"{getattr(env, '__module__', '?')}.{getattr(env, '__qualname__', repr(env))}"


def gym_sweep(
    env: EnvSpec,
    cells: Union[Mapping[str, Mapping[str, Any]], Sequence[Mapping[str, Any]], Mapping[str, Any]],
    *,
    runs: Optional[int] = None,
    episodes: Optional[int] = None,
    eval_every: Optional[int] = None,
    eval_episodes: Optional[int] = None,
    max_env_steps: Optional[int] = None,
    seed: Optional[int] = None,
    out: Optional[Union[str, os.PathLike]] = None,
    force: bool = False,
    address: Optional[str] = None,
    num_cpus: Optional[int] = None,
    max_retries: int = 3,
    progress: bool = True,
    before_run: Optional[Callable[[str, int], None]] = None,
) -> GymSweepResult:
    """Train TD-FALCON on a Gymnasium task for every (cell, run), each run one Ray task.

    - ``env``: a Gymnasium id (``"CartPole-v1"``) or a factory (a function or class; it is
      pickled to the workers, so a module-level function, a closure or a lambda).
    - ``cells``: ``{name: cell}``, a list of cells (``cell0``, ``cell1``...), or one cell. A
      cell is a dict with any of: ``env`` (keywords of ``gym.make(env, ...)`` or of the
      factory), ``observation`` (of :class:`tdfalcon.FalconObservation`: ``names``,
      ``bounds``, ``values``, ``actions``, ``action_name``; the schema rules are written
      against), ``preset`` (``"default"``), ``agent`` (keywords of :class:`tdfalcon.TDFalcon`),
      ``rules`` (rule text, or a path: an ``os.PathLike`` is read on the driver, a string
      path by each worker as ``insert_rules`` reads it; None: no rules),
      ``reward_scaling`` (a :mod:`tdfalcon.rewards` scaling), ``train`` (``runs``,
      ``episodes``, ``eval_every``, ``eval_episodes``, ``max_env_steps``, ``seed``).
      :func:`grid` builds a product, e.g. over ``agent.state.vigilance`` and ``rules``.
    - ``runs``, ``episodes``, ``eval_every``, ``eval_episodes`` (10), ``max_env_steps``,
      ``seed`` (0): as for :func:`tdfalcon.train`, winning over every cell's ``train``.
    - ``out``, ``force``, ``address``, ``num_cpus``, ``max_retries``, ``progress``: as for
      :func:`sweep`; ``before_run(cell, run)`` (0-based run) is called in the worker first.

    Each run is :func:`tdfalcon.train` with ``seed = _tdfalcon.sweep_run_seed(seed, run)``
    for the agent and the environment: from the sweep seed and the run index alone, so run
    ``r`` of every cell meets the same starts, and the tables are the same whatever the
    number of workers. Every cell is checked (its keys, its environment, its agent settings and
    rules, built once) before any task runs; a bad one is an error naming the cell.
    """
    _ray()
    _check_run_options("gym_sweep", force=force, address=address, num_cpus=num_cpus,
                       max_retries=max_retries, progress=progress, before_run=before_run)
    _check_env(env)
    cells = _cells_of(cells, GYM_CELL_KEYS)
    if not cells:
        raise ValueError("gym_sweep: no cell to run")
    overrides = {"runs": runs, "episodes": episodes, "eval_every": eval_every,
                 "eval_episodes": eval_episodes, "max_env_steps": max_env_steps, "seed": seed}
    try:
        _check_train(overrides)
    except ValueError as e:
        raise ValueError(f"gym_sweep: {e}") from None
    checked, settings = {}, {}
    for name, config in cells.items():
        try:
            checked[name] = _check_gym_cell(env, config)
            settings[name] = _gym_settings(checked[name], overrides)
        except _BAD_INPUT as e:
            raise _prefixed(e, f"gym_sweep: cell {name}")
    _check_out_folders(out, checked, force, "gym_sweep")
    ray = _start_ray(address, num_cpus)
    tasks = {
        (name, run): (env, checked[name], name, run, settings[name]["run_seeds"][run],
                      settings[name], before_run)
        for name in checked
        for run in range(settings[name]["runs"])
    }
    results, wall_time = _run_tasks(ray, _gym_run, tasks, max_retries=max_retries,
                                    progress=progress)
    per_cell = {name: [results[(name, run)] for run in range(settings[name]["runs"])]
                for name in checked}
    workers = int(ray.cluster_resources().get("CPU", 0))
    result = GymSweepResult(_env_name(env), checked, settings, per_cell, wall_time, workers)
    if out is not None:
        _write_or_keep(result, out, "gym_sweep")
    return result
