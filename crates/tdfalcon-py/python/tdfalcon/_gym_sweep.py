"""Sweeps of any Gymnasium task on Ray (:func:`gym_sweep`; the public API is
:mod:`tdfalcon.sweep`)."""

from __future__ import annotations

import functools
import json
import numbers
import os
import sys
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping, Optional, Sequence, Union

from . import _tdfalcon
from ._sweep_ray import (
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

GYM_CELL_KEYS = ("env", "observation", "preset", "agent", "rules", "reward_scaling", "train")
"""The keys of a Gymnasium sweep's cell (see :func:`gym_sweep`)."""

GYM_TRAIN_KEYS = ("runs", "episodes", "eval_every", "eval_every_steps", "eval_episodes", "max_env_steps",
                  "seed", "replay")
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
    for key, minimum in (("runs", 1), ("episodes", 1), ("eval_every", 1), ("eval_every_steps", 1),
                         ("eval_episodes", 0), ("max_env_steps", 1), ("seed", 0), ("replay", 0)):
        value = settings.get(key)
        if value is None:
            continue
        if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < minimum:
            kind = "a positive integer" if minimum == 1 else f"an integer >= {minimum}"
            raise ValueError(f"{prefix}{key} must be {kind}, got {value!r}")
    if settings.get("eval_every") is not None and settings.get("eval_every_steps") is not None:
        raise ValueError(f"give {prefix}eval_every (episodes) or {prefix}eval_every_steps "
                         "(environment steps), not both")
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
    s = {"runs": None, "episodes": None, "eval_every": None, "eval_every_steps": None,
         "eval_episodes": 10, "max_env_steps": None, "seed": 0, "replay": 0}
    s.update({k: int(v) for k, v in table.items() if v is not None})
    given = {k: int(v) for k, v in overrides.items() if v is not None}
    # The sweep's evaluation schedule replaces the cell's whole: one kind of schedule per run.
    if "eval_every" in given or "eval_every_steps" in given:
        s["eval_every"] = s["eval_every_steps"] = None
    s.update(given)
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
                        eval_every_steps=settings["eval_every_steps"], replay=settings["replay"],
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
    """Per cell, the resolved ``runs``, ``episodes``, ``eval_every``, ``eval_every_steps``,
    ``eval_episodes``, ``max_env_steps``, ``seed`` and ``run_seeds`` (run ``r``'s seed,
    0-based)."""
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
            + (f"every {s['eval_every']} training episodes and at the end" if s["eval_every"]
               else f"every {s['eval_every_steps']} environment steps and at the end"
               if s["eval_every_steps"] else "at the end")
            + (f". Experience replay: {s['replay']} stored transitions learned again a step" if s["replay"] else "")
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
    eval_every_steps: Optional[int] = None,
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
      ``episodes``, ``eval_every``, ``eval_every_steps``, ``eval_episodes``,
      ``max_env_steps``, ``seed``, ``replay``: :func:`tdfalcon.train`'s experience replay).
      :func:`grid` builds a product, e.g. over ``agent.state.vigilance`` and ``rules``.
    - ``runs``, ``episodes``, ``eval_every``, ``eval_every_steps``, ``eval_episodes`` (10),
      ``max_env_steps``, ``seed`` (0): as for :func:`tdfalcon.train`, winning over every
      cell's ``train`` (a schedule given here, in episodes or in steps, replaces the cell's).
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
                 "eval_every_steps": eval_every_steps, "eval_episodes": eval_episodes,
                 "max_env_steps": max_env_steps, "seed": seed}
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
