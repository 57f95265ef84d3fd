"""Sweeps of Gymnasium tasks on real Ray with real environments: one worker and two give the
same tables and files, a run is `tdfalcon.train` with its seed, a killed worker costs no
result, and bad cells fail before any task, naming what is wrong."""

import pathlib

import gymnasium as gym
import pytest

ray = pytest.importorskip("ray")
pd = pytest.importorskip("pandas")

import tdfalcon  # noqa: E402
from tdfalcon import _tdfalcon  # noqa: E402
from tdfalcon.rewards import DiscountedMinMax  # noqa: E402
from tdfalcon.sweep import grid, gym_sweep  # noqa: E402

EXAMPLE_RULES = pathlib.Path(__file__).resolve().parents[1] / "examples" / "rules"
RULES = """\
FallingRight: IF PoleAngle >= 0 AND PoleAngularVelocity >= 0 THEN Push Right
FallingLeft:  IF PoleAngle <= 0 AND PoleAngularVelocity <= 0 THEN Push Left
"""
OBSERVATION = dict(
    names=["CartPosition", "CartVelocity", "PoleAngle", "PoleAngularVelocity"],
    bounds={"CartPosition": (-2.4, 2.4), "CartVelocity": (-3.0, 3.0), "PoleAngle": (-0.21, 0.21),
            "PoleAngularVelocity": (-3.5, 3.5)},
    actions=["Left", "Right"], action_name="Push")
AGENT = dict(state={"vigilance": 0.85}, discount=0.9, epsilon_decay=0.0001,
             performance_vigilance_state=0.0)
BASE = {"observation": OBSERVATION, "agent": AGENT, "reward_scaling": DiscountedMinMax(0, 1)}
# Four cells: two state vigilances, with and without the rules.
CELLS = grid(BASE, **{"agent.state.vigilance": [0.85, 0.95], "rules": {"none": None, "pole": RULES}})
SETTINGS = dict(runs=2, episodes=12, eval_every=6, eval_episodes=3, seed=5)
FILES = ["episodes.csv", "evaluations.csv", "summary.csv"]


@pytest.fixture(scope="module")
def one_worker(tmp_path_factory):
    """The sweep on a Ray of 1 CPU (started and stopped here)."""
    ray.shutdown()
    ray.init(address="local", num_cpus=1, include_dashboard=False, log_to_driver=False)
    out = tmp_path_factory.mktemp("one")
    try:
        result = gym_sweep("CartPole-v1", CELLS, out=out, progress=False, **SETTINGS)
    finally:
        ray.shutdown()
    return result, out


@pytest.fixture(scope="module")
def two_cpus(one_worker):
    """Ray with 2 CPUs, after the one-worker sweep, for the rest of the module."""
    ray.shutdown()
    ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


@pytest.fixture(scope="module")
def two_workers(two_cpus, tmp_path_factory):
    out = tmp_path_factory.mktemp("two")
    return gym_sweep("CartPole-v1", CELLS, out=out, progress=False, **SETTINGS), out


def test_one_and_two_workers_give_the_same_tables_and_files(one_worker, two_workers):
    (one, one_out), (two, two_out) = one_worker, two_workers
    assert (one.workers, two.workers) == (1, 2)
    assert list(two.cells) == ["agent.state.vigilance=0.85,rules=none",
                               "agent.state.vigilance=0.85,rules=pole",
                               "agent.state.vigilance=0.95,rules=none",
                               "agent.state.vigilance=0.95,rules=pole"]
    for table in ("episodes", "evaluations", "summary"):
        pd.testing.assert_frame_equal(getattr(one, table), getattr(two, table))
    for cell in two.cells:
        for name in FILES:
            assert (one_out / cell / name).read_bytes() == (two_out / cell / name).read_bytes()
        report = (two_out / cell / "report.md").read_text()
        assert f"sweep cell `{cell}`" in report and "on 2 Ray workers" in report
    # 4 cells x 2 runs x 12 episodes; evaluations after 6 and 12 episodes.
    assert len(two.episodes) == 4 * 2 * 12 and len(two.evaluations) == 4 * 2 * 2
    assert list(two.episodes.columns) == ["cell", "run", "seed", "episode", "env_steps", "return",
                                          "length", "success", "terminated", "truncated", "nodes",
                                          "epsilon", "clipped"]
    # Different settings give different runs (the cells are not all the same run).
    returns = two.episodes.groupby("cell", sort=False)["return"].apply(tuple)
    assert len(set(returns)) == 4


def test_a_run_is_train_with_the_seed_of_its_index(two_workers):
    result, _ = two_workers
    seeds = [_tdfalcon.sweep_run_seed(5, r) for r in range(2)]
    assert seeds[0] != seeds[1]
    for cell, config in result.cells.items():
        assert result.settings[cell]["run_seeds"] == seeds   # the same starts in every cell
        for run, seed in enumerate(seeds, start=1):
            env = tdfalcon.FalconObservation(gym.make("CartPole-v1"), **OBSERVATION)
            agent = tdfalcon.agent_for(env, seed=seed, **config["agent"])
            if config["rules"] is not None:
                agent.insert_rules(config["rules"], schema=env.schema)
            history = tdfalcon.train(agent, env, 12, eval_every=6, eval_episodes=3, seed=seed,
                                     reward_scaling=DiscountedMinMax(0, 1), progress=False)
            mine = result.history(cell, run)
            strip = lambda records: [{k: v for k, v in r.items() if k != "seconds"} for r in records]
            assert strip(mine.episodes) == strip(history.episodes)
            assert mine.evaluations == history.evaluations
            frame = result.episodes
            assert (frame[(frame.cell == cell) & (frame.run == run)].seed == seed).all()


def test_the_summary_is_worked_out_from_the_tables(two_workers):
    result, out = two_workers
    episodes, evaluations, summary = result.episodes, result.evaluations, result.summary
    for _, row in summary.iterrows():
        ev = evaluations[(evaluations.cell == row.cell) & (evaluations.episode == 12)]
        ep = episodes[episodes.cell == row.cell]
        finals = list(ev.mean_return)
        assert len(finals) == 2 and row.runs == 2
        assert row.final_return == pytest.approx(sum(finals) / 2)
        assert row.final_return_sd == pytest.approx(abs(finals[0] - finals[1]) / 2 ** 0.5)
        assert row.train_return == pytest.approx(ep["return"].mean())
        assert row.env_steps == pytest.approx(ep[ep.episode == 12].env_steps.mean())
        assert row.nodes == pytest.approx(ep[ep.episode == 12].nodes.mean())
        assert pd.isna(row.final_success_rate)   # CartPole reports no success
        written = pd.read_csv(out / row.cell / "summary.csv")
        assert written.final_return[0] == pytest.approx(row.final_return)


def test_a_run_seed_depends_on_the_run_index_alone(two_workers):
    """One run of one cell is the first run of the two-run sweep."""
    result, _ = two_workers
    cell = "agent.state.vigilance=0.95,rules=none"
    alone = gym_sweep("CartPole-v1", {cell: CELLS[cell]}, progress=False, **dict(SETTINGS, runs=1))
    pd.testing.assert_frame_equal(alone.episodes,
                                  result.episodes[(result.episodes.cell == cell) & (result.episodes.run == 1)]
                                  .reset_index(drop=True))


def test_a_killed_worker_costs_no_result(two_workers, sweep_with_a_killed_worker):
    """The first attempt of run 0 of one cell writes its worker's pid and sleeps; the test kills
    that worker; Ray runs the task again and the sweep returns every run, unchanged."""
    result, _ = two_workers
    target = "agent.state.vigilance=0.85,rules=pole"
    cells = {name: CELLS[name] for name in list(CELLS)[:2]}
    again = sweep_with_a_killed_worker(
        lambda cell, run: (cell, run) == (target, 0),
        lambda hook: gym_sweep("CartPole-v1", cells, before_run=hook, max_retries=2,
                               progress=False, **SETTINGS),
    )
    expected = result.episodes[result.episodes.cell.isin(cells)].reset_index(drop=True)
    pd.testing.assert_frame_equal(again.episodes, expected)


def test_a_factory_env_rules_from_a_file_and_per_cell_settings(two_cpus):
    """A factory (a closure, sent to the workers by value) with per-cell keywords, a rule file,
    a cell's own step budget and no evaluation in another cell."""
    def frozen_lake(**kwargs):
        return gym.make("FrozenLake-v1", **kwargs)

    tabular = dict(state={"vigilance": 1.0}, performance_vigilance_reward=0.0,
                   performance_vigilance_state=0.0, discount=0.99)
    base = {"env": {"is_slippery": False},
            "observation": dict(names=["Cell"], values={"Cell": [f"c{i}" for i in range(16)]},
                                actions=["Left", "Down", "Right", "Up"], action_name="Move"),
            "agent": tabular, "rules": EXAMPLE_RULES / "frozenlake.rules",
            "train": {"eval_episodes": 5}}
    cells = {"rules": base,
             "rules-150-steps": dict(base, train={"eval_episodes": 5, "max_env_steps": 150}),
             "none-no-eval": dict(base, rules=None, train={"eval_episodes": 0})}
    result = gym_sweep(frozen_lake, cells, runs=2, episodes=100, progress=False)
    assert result.env.endswith("frozen_lake")
    assert result.cells["rules"]["rules"] == (EXAMPLE_RULES / "frozenlake.rules").read_text()
    summary = result.summary.set_index("cell")
    # The rule set is the safe path: every greedy episode of every run reaches the goal.
    assert summary.loc["rules", "final_return"] == 1.0
    assert (result.evaluations[result.evaluations.cell == "rules"].no_node_steps == 0).all()
    steps = result.episodes.groupby(["cell", "run"]).env_steps.max()
    # No hole is one step from the start, so 100 episodes take at least 200 steps.
    assert (steps["rules-150-steps"] == 150).all() and (steps["rules"] >= 200).all()
    assert not (result.evaluations.cell == "none-no-eval").any()
    assert pd.isna(summary.loc["none-no-eval", "final_return"])
    assert summary.loc["none-no-eval", "episodes"] == 100


def test_evaluations_every_n_steps_replace_the_cells_schedule(two_cpus, tmp_path):
    """``eval_every_steps`` given to the sweep replaces a cell's ``eval_every``: each run is
    ``tdfalcon.train(..., eval_every_steps=N)`` with its seed, evaluated at every N-th step."""
    cell = dict(BASE, train={"eval_every": 6})
    result = gym_sweep("CartPole-v1", {"steps": cell}, runs=1, episodes=12, eval_every_steps=100,
                       eval_episodes=2, seed=5, out=tmp_path, progress=False)
    assert result.settings["steps"]["eval_every"] is None
    assert result.settings["steps"]["eval_every_steps"] == 100
    seed = _tdfalcon.sweep_run_seed(5, 0)
    env = tdfalcon.FalconObservation(gym.make("CartPole-v1"), **OBSERVATION)
    agent = tdfalcon.agent_for(env, seed=seed, **AGENT)
    history = tdfalcon.train(agent, env, 12, eval_every_steps=100, eval_episodes=2, seed=seed,
                             reward_scaling=DiscountedMinMax(0, 1), progress=False)
    mine = result.history("steps", 1)
    assert mine.evaluations == history.evaluations
    steps = [e["env_steps"] for e in mine.evaluations]
    total = mine.episodes[-1]["env_steps"]
    assert steps == [100 * k for k in range(1, total // 100 + 1) if 100 * k < total] + [total]
    assert "every 100 environment steps and at the end" in (tmp_path / "steps" / "report.md").read_text()


def test_a_cell_may_ask_for_experience_replay(two_cpus):
    """A cell's ``train.replay`` is ``tdfalcon.train(..., replay=k)`` with the run's seed."""
    cell = dict(BASE, train={"replay": 2})
    result = gym_sweep("CartPole-v1", {"replay": cell}, runs=1, episodes=8, eval_episodes=2, seed=5,
                       progress=False)
    seed = _tdfalcon.sweep_run_seed(5, 0)
    env = tdfalcon.FalconObservation(gym.make("CartPole-v1"), **OBSERVATION)
    agent = tdfalcon.agent_for(env, seed=seed, **AGENT)
    history = tdfalcon.train(agent, env, 8, eval_episodes=2, seed=seed, replay=2,
                             reward_scaling=DiscountedMinMax(0, 1), progress=False)
    mine = result.history("replay", 1)
    assert mine.evaluations == history.evaluations
    assert [e["nodes"] for e in mine.episodes] == [e["nodes"] for e in history.episodes]


def test_grid_axes_may_be_labelled():
    cells = grid({"agent": {"discount": 0.9}}, **{"agent.discount": [0.9, 0.99],
                                                  "rules": {"none": None, "pole": RULES}})
    assert list(cells) == ["agent.discount=0.9,rules=none", "agent.discount=0.9,rules=pole",
                           "agent.discount=0.99,rules=none", "agent.discount=0.99,rules=pole"]
    assert cells["agent.discount=0.99,rules=pole"] == {"agent": {"discount": 0.99}, "rules": RULES}
    with pytest.raises(TypeError, match=r"axis `rules` must be a list of values or a dict"):
        grid(rules="none")


@pytest.mark.parametrize("env, cells, settings, error, match", [
    ("CartPol-v1", BASE, {}, ValueError, r"gym_sweep: unknown environment id `CartPol-v1`: .*CartPole"),
    ("CartPole-v1", grid(BASE, **{"agent.state.vigilanc": [0.9]}), {}, ValueError,
     r"cell agent.state.vigilanc=0.9: agent: unknown parameter `state.vigilanc` \(expected one of alpha"),
    ("CartPole-v1", grid(BASE, **{"agnt.discount": [0.9]}), {}, ValueError,
     r"cell agnt.discount=0.9: unknown key `agnt` \(expected one of env, observation, preset"),
    ("CartPole-v1", grid(BASE, **{"train.episode": [5]}), {}, ValueError,
     r"cell train.episode=5: train: unknown key `episode`"),
    ("CartPole-v1", BASE, {"runs": 0}, ValueError, r"gym_sweep: runs must be a positive integer, got 0"),
    ("CartPole-v1", dict(BASE, train={"runs": 0}), {}, ValueError,
     r"cell cell: train.runs must be a positive integer, got 0"),
    ("CartPole-v1", BASE, {"episodes": None}, ValueError, r"cell cell: give episodes= to gym_sweep"),
    ("CartPole-v1", BASE, {"episodes": 2.5}, ValueError,
     r"gym_sweep: episodes must be a positive integer, got 2.5"),
    ("CartPole-v1", dict(BASE, train={"eval_episodes": -1}), {}, ValueError,
     r"cell cell: train.eval_episodes must be an integer >= 0, got -1"),
    ("CartPole-v1", dict(BASE, train={"eval_every": 2, "eval_every_steps": 50}), {}, ValueError,
     r"cell cell: give train.eval_every \(episodes\) or train.eval_every_steps \(environment steps\), not both"),
    ("CartPole-v1", dict(BASE, train={"replay": -1}), {}, ValueError,
     r"cell cell: train.replay must be an integer >= 0, got -1"),
    ("CartPole-v1", BASE, {"eval_every_steps": 0}, ValueError,
     r"gym_sweep: eval_every_steps must be a positive integer, got 0"),
    ("CartPole-v1", BASE, {"eval_every": 2, "eval_every_steps": 50}, ValueError,
     r"gym_sweep: give eval_every \(episodes\) or eval_every_steps"),
    ("CartPole-v1", dict(BASE, rules="IF PoleAngle >= 0.5 THEN Push Up"), {}, tdfalcon.RulesError,
     r"(?s)cell cell: rules: .*unknown value `Up` for attribute `Push`"),
    ("CartPole-v1", dict(BASE, observation={"names": ["a"]}), {}, ValueError,
     r"cell cell: observation: .*"),
    ("CartPole-v1", dict(BASE, env={"foo": 1}), {}, TypeError, r"cell cell: env: .*foo"),
    ("CartPole-v1", dict(BASE, rules=pathlib.Path("/nonexistent/cartpole.rules")), {},
     FileNotFoundError, r"gym_sweep: cell cell: rules: No such file or directory: '/nonexistent/cartpole.rules'"),
    ("CartPole-v1", dict(BASE, reward_scaling="minmax"), {}, TypeError,
     r"cell cell: reward_scaling: expected a tdfalcon.rewards scaling"),
])
def test_bad_input_fails_before_any_task_naming_what(env, cells, settings, error, match, tmp_path):
    ray_was_up = ray.is_initialized()
    with pytest.raises(error, match=match):
        gym_sweep(env, cells, progress=False, before_run=task_mark(tmp_path),
                  **{"runs": 1, "episodes": 3, **settings})
    assert not (tmp_path / "task-ran").exists()
    assert ray.is_initialized() == ray_was_up   # the checks come before Ray is started


def task_mark(folder):
    """A `before_run` that leaves a file in `folder` when a task runs."""
    mark = str(folder / "task-ran")

    def before_run(cell, run):
        open(mark, "w").close()

    return before_run


def test_a_folder_with_results_is_not_overwritten(tmp_path):
    (tmp_path / "cell").mkdir()
    (tmp_path / "cell" / "episodes.csv").write_text("old")
    with pytest.raises(FileExistsError, match=r"gym_sweep: the output folder .*cell exists"):
        gym_sweep("CartPole-v1", BASE, runs=1, episodes=3, out=tmp_path, progress=False,
                  before_run=task_mark(tmp_path))
    assert not (tmp_path / "task-ran").exists()
    assert (tmp_path / "cell" / "episodes.csv").read_text() == "old"
