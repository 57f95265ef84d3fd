"""Inputs that once took the interpreter down, hung it or lost work: each is now a clean error,
bounded, or kept."""

import itertools
import json
import os
import pickle
import subprocess
import sys
import threading
import time

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces

import tdfalcon
from tdfalcon import sweep as sweep_module


class NeverEnding(gym.Env):
    """An environment whose episodes never end (no terminal state, no time limit); it records
    the actions it is given and refuses one outside its action space."""

    def __init__(self, width=4, actions=spaces.Discrete(3), terminated=False):
        self.observation_space = spaces.Box(0.0, 1.0, (width,), np.float32)
        self.action_space = actions
        self.actions = []
        self._terminated = terminated

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return np.full(self.observation_space.shape, 0.5, np.float32), {}

    def step(self, action):
        if not self.action_space.contains(action):
            raise ValueError(f"action {action!r} is not in {self.action_space}")
        self.actions.append(int(action))
        obs = self.np_random.random(self.observation_space.shape).astype(np.float32)
        return obs, 0.0, self._terminated, False, {}


def small_agent(width=4, actions=3, seed=0):
    return tdfalcon.TDFalcon(state_width=width, actions=actions, seed=seed)


# ---------------------------------------------------------------- nesting and sizes


def test_self_referential_and_deeply_nested_parameters_are_value_errors():
    d = {}
    d["x"] = d
    lst = []
    lst.append(lst)
    deep = 0
    for _ in range(30_000):
        deep = [deep]
    for bad in (d, lst, deep):
        with pytest.raises(ValueError, match="nested more than 64 levels deep"):
            tdfalcon.TDFalcon(state=bad)
        with pytest.raises(ValueError, match="nested more than 64 levels deep"):
            tdfalcon.FusionART([bad])
    cell = {"agent": {}}
    cell["agent"]["state"] = cell
    with pytest.raises(ValueError, match="nested more than 64 levels deep"):
        tdfalcon._tdfalcon.minefield_experiment(cell)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"actions": 2**31}, r"actions = 2147483648 must be an integer in \[1, 16777216\]"),
        ({"state_width": 2**62, "actions": 2**62}, r"state_width = 4611686018427387904 must be"),
        ({"state_width": 2**24 + 1}, r"state_width = 16777217 must be an integer in \[1, 16777216\]"),
        ({"state_width": 2**24, "actions": 5}, r"state_width \+ actions \+ 2 = 16777223 is over the limit"),
        ({"actions": 0}, r"actions = 0 must be an integer in \[1, 16777216\]"),
        ({"state_width": -1}, r"state_width = -1 must be an integer"),
    ],
)
def test_absurd_sizes_are_value_errors_before_anything_is_allocated(kwargs, message):
    with pytest.raises(ValueError, match=message):
        tdfalcon.TDFalcon(**kwargs)


def test_experiment_runs_and_trials_over_the_command_s_limits_are_value_errors():
    with pytest.raises(ValueError, match="trials 1000000000000 is over the limit of 10000000"):
        tdfalcon._tdfalcon.minefield_run({}, "AV", 0, trials=10**12)
    with pytest.raises(ValueError, match="runs 20000 is over the limit of 10000"):
        tdfalcon._tdfalcon.minefield_experiment({}, runs=20_000)


def test_fusion_art_widths_over_the_limit_are_value_errors():
    with pytest.raises(ValueError, match=r"channel 1: width 4611686018427387904 is over the limit of 16777216"):
        tdfalcon.FusionART(widths=[4, 2**62])
    with pytest.raises(ValueError, match=r"add up to more than the limit of 16777216"):
        tdfalcon.FusionART(widths=[2**23, 2**23, 1])


def test_an_agent_as_wide_as_the_limit_allows_saves_loads_and_pickles(tmp_path):
    assert tdfalcon.MAX_NETWORK_WIDTH == 2**24
    widest = tdfalcon.MAX_NETWORK_WIDTH - 2 - 2
    agent = tdfalcon.TDFalcon(state_width=widest, actions=2)
    for name in ("agent.falcon", "agent.json"):
        agent.save(tmp_path / name)
        assert tdfalcon.TDFalcon.load(tmp_path / name).state_width == widest
    assert pickle.loads(pickle.dumps(agent)).state_width == widest


def test_json_agent_files_whose_per_node_records_do_not_fit_the_nodes_are_refused():
    agent = small_agent()
    obs = np.full(4, 0.5)
    agent.learn(obs, 0, 1.0, obs, True)
    assert agent.node_count == 1
    good = json.loads(agent.to_bytes(json=True))
    for field, value, message in (
        ("selections", [0, 0, 7], "3 selection counts for 1 nodes"),
        ("node_since", [0, 0], r"2 node creation trials \(`node_since`\) for 1 nodes"),
    ):
        edited = json.loads(json.dumps(good))
        edited["agent"][field] = value
        with pytest.raises(tdfalcon.AgentFileError, match=message):
            tdfalcon.TDFalcon.from_bytes(json.dumps(edited).encode())


# ---------------------------------------------------------------- bounded and interruptible


def test_the_final_evaluation_after_max_env_steps_is_bounded():
    env = NeverEnding()
    start = time.monotonic()
    history = tdfalcon.train(small_agent(), env, 3, max_env_steps=100, eval_episodes=1, progress=False,
                             eval_env=NeverEnding())
    assert history.env_steps == 100
    assert history.evaluations[-1]["mean_length"] == tdfalcon.training.EVAL_MAX_STEPS
    assert time.monotonic() - start < 60
    history = tdfalcon.train(small_agent(), env, 2, max_episode_steps=7, eval_episodes=2, progress=False)
    assert [e["length"] for e in history.episodes] == [7, 7]
    assert all(e["truncated"] for e in history.episodes)
    assert history.evaluations[-1]["mean_length"] == 7
    result = tdfalcon.evaluate(small_agent(), env, 1, max_steps=11)
    assert result["lengths"] == [11]


def test_run_episode_on_a_never_ending_environment_is_bounded_by_max_steps():
    agent = small_agent()
    result = tdfalcon.run_episode(agent, NeverEnding(), seed=1, max_steps=25)
    assert result["steps"] == 25 and result["truncated"] and not result["terminated"]
    result = agent.run_episode(NeverEnding(), 1, False, 9)
    assert result["steps"] == 9 and result["truncated"]
    native = tdfalcon.MinefieldEnv()
    result = tdfalcon.run_episode(tdfalcon.TDFalcon(), native, seed=3, max_steps=2)
    assert result["steps"] <= 2
    for bad, error in ((0, ValueError), (-1, ValueError), (1.5, TypeError), ("3", TypeError)):
        with pytest.raises(error, match="max_steps"):
            agent.run_episode(NeverEnding(), 1, True, bad)


def fifo(tmp_path, name):
    path = tmp_path / name
    os.mkfifo(path)
    return path


def unblock_later(path, seconds=3.0):
    """If the call under test opens the FIFO and waits for a writer, one comes after
    `seconds`, from another process (a thread could not run while the call holds the
    interpreter), so that the test fails rather than hangs on code that blocks."""
    code = ("import os, sys, time; time.sleep(float(sys.argv[2]))\n"
            "try: os.close(os.open(sys.argv[1], os.O_WRONLY | os.O_NONBLOCK))\n"
            "except OSError: pass")
    return subprocess.Popen([sys.executable, "-c", code, str(path), str(seconds)])


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs FIFOs")
def test_agent_and_rule_files_that_are_fifos_are_refused_at_once(tmp_path):
    agent_fifo = fifo(tmp_path, "agent.falcon")
    rules_fifo = fifo(tmp_path, "p1.rules")
    schema = tdfalcon.Schema([("x", None)], ["a", "b"])
    calls = [
        (lambda: tdfalcon.TDFalcon.load(agent_fifo), agent_fifo),
        (lambda: tdfalcon.TDFalcon().insert_rules(rules_fifo), rules_fifo),
        (lambda: tdfalcon.TDFalcon().insert_rules(str(rules_fifo)), rules_fifo),
        (lambda: schema.check_rules(rules_fifo), rules_fifo),
    ]
    for call, path in calls:
        unblock_later(path)
        start = time.monotonic()
        with pytest.raises(OSError, match=r"FIFO \(named pipe\), not a regular file"):
            call()
        assert time.monotonic() - start < 1.0
    with pytest.raises(IsADirectoryError, match="it is a folder"):
        tdfalcon.TDFalcon.load(tmp_path)


class Interrupter:
    """Ctrl-C from outside: another process sends this one SIGINT after `seconds` (a thread
    could not run while a Rust loop holds the interpreter) and reports when it did."""

    def __init__(self, seconds):
        code = ("import os, signal, sys, time; time.sleep(float(sys.argv[2])); print(time.time(), flush=True); "
                "os.kill(int(sys.argv[1]), signal.SIGINT)")
        self.process = subprocess.Popen([sys.executable, "-c", code, str(os.getpid()), str(seconds)],
                                        stdout=subprocess.PIPE, text=True)

    def latency(self, caught):
        """Seconds from the signal to `caught` (a `time.time()`)."""
        sent = float(self.process.stdout.readline())
        self.process.wait()
        return caught - sent

    def cancel(self):
        if self.process.poll() is None:
            self.process.kill()
            self.process.wait()


def assert_usable(agent, width):
    obs = np.full(width, 0.5)
    assert agent.act(obs) in range(agent.action_count)
    agent.learn(obs, 0, 0.5, obs, True)
    assert tdfalcon.TDFalcon.from_bytes(agent.to_bytes()).node_count == agent.node_count


@pytest.mark.parametrize("loop", ["train", "evaluate", "run_episode", "run_episode_greedy"])
def test_ctrl_c_gets_out_of_every_loop_within_a_second_and_leaves_the_agent_usable(loop):
    agent = small_agent()
    env = NeverEnding()
    calls = {
        "train": lambda: tdfalcon.train(agent, env, 10**9, progress=False),
        "evaluate": lambda: tdfalcon.evaluate(agent, env, 10**9, max_steps=None),
        "run_episode": lambda: tdfalcon.run_episode(agent, env, seed=0),
        "run_episode_greedy": lambda: tdfalcon.run_episode(agent, env, seed=0, learn=False),
    }
    interrupter = Interrupter(0.5)
    try:
        with pytest.raises(KeyboardInterrupt):
            calls[loop]()
        caught = time.time()
    finally:
        interrupter.cancel()
    assert interrupter.latency(caught) < 1.0
    assert_usable(agent, 4)


def test_ctrl_c_gets_out_of_a_minefield_run_that_holds_no_interpreter_lock():
    # Ten million trials would take minutes; the run lets Python check for Ctrl-C as it goes.
    interrupter = Interrupter(0.5)
    try:
        with pytest.raises(KeyboardInterrupt):
            tdfalcon._tdfalcon.minefield_run({}, "AV", 0, trials=10**7)
        caught = time.time()
    finally:
        interrupter.cancel()
    assert interrupter.latency(caught) < 1.0
    # The next run is unaffected: the same numbers as an uninterrupted one.
    a = tdfalcon._tdfalcon.minefield_run({}, "AV", 0, trials=200)
    b = tdfalcon._tdfalcon.minefield_run({}, "AV", 0, trials=200)
    assert a == b and a["trial"][-1] == 200


def test_ctrl_c_gets_out_of_reading_an_endless_iterator_written_in_c():
    agent = tdfalcon.TDFalcon()
    agent.learn(np.full(18, 0.5), 0, 1.0, np.full(18, 0.5), True)
    interrupter = Interrupter(0.5)
    try:
        with pytest.raises(KeyboardInterrupt):
            agent.extract_rules(states=itertools.repeat(np.full(18, 0.5)), prune=True)
        caught = time.time()
    finally:
        interrupter.cancel()
    assert interrupter.latency(caught) < 1.0
    schema = tdfalcon.Schema([("x", None)], ["a"])
    with pytest.raises(ValueError, match="values: more than the 1 state attributes"):
        schema.encode(itertools.repeat(0.5))


# ---------------------------------------------------------------- actions, episodes, threads


@pytest.mark.parametrize("start", [5, -2])
def test_discrete_action_spaces_with_a_start_get_their_own_actions(start):
    space = spaces.Discrete(3, start=start)
    env = NeverEnding(actions=space)
    tdfalcon.train(small_agent(), env, 2, max_episode_steps=20, eval_episodes=1, progress=False)
    tdfalcon.evaluate(small_agent(), env, 1, max_steps=20)
    tdfalcon.run_episode(small_agent(), env, seed=0, max_steps=20)
    tdfalcon.run_episode(small_agent(), env, seed=0, learn=False, max_steps=20)
    assert len(env.actions) > 60
    assert set(env.actions) <= {start, start + 1, start + 2}


def test_a_refused_begin_episode_leaves_the_open_episode_open():
    agent = small_agent()
    obs = np.full(4, 0.5)
    agent.begin_episode(obs)
    before = agent.to_bytes()
    with pytest.raises(ValueError, match=r"obs\[0\]: value NaN"):
        agent.begin_episode(np.r_[np.nan, obs[1:]])
    with pytest.raises(ValueError, match="action_mask"):
        agent.begin_episode(obs, [1, 1])
    assert agent.to_bytes() == before
    assert agent.step(0.5, obs, False) in range(3)


def test_a_step_from_another_thread_than_the_episode_s_is_refused():
    agent = small_agent()
    obs = np.full(4, 0.5)
    thread = threading.Thread(target=agent.begin_episode, args=(obs,))
    thread.start()
    thread.join()
    with pytest.raises(RuntimeError, match="agent in use by another thread"):
        agent.step(0.5, obs, False)
    copy = agent.copy()  # a copy goes on in the thread that steps it first
    assert copy.step(0.5, obs, False) in range(3)
    agent.begin_episode(obs)
    assert agent.step(0.5, obs, False) in range(3)


class Slow(NeverEnding):
    """Sleeps in every step (letting other threads run), and ends after `steps` steps; calls
    `inside(action)` from its step when given."""

    def __init__(self, steps, inside=None):
        super().__init__()
        self.left = steps
        self.inside = inside

    def step(self, action):
        time.sleep(0.01)
        if self.inside is not None:
            self.inside(action)
        self.left -= 1
        obs, reward, _, truncated, info = super().step(action)
        return obs, reward, self.left <= 0, truncated, info


def test_calls_from_another_thread_during_run_episode_are_refused_clearly():
    agent = small_agent()
    done = {}
    thread = threading.Thread(target=lambda: done.update(result=agent.run_episode(Slow(60), 0)))
    thread.start()
    time.sleep(0.2)
    refused = []
    for call in (lambda: agent.act(np.full(4, 0.5)), lambda: agent.node_count, lambda: agent.to_bytes(),
                 lambda: pickle.dumps(agent), lambda: agent.run_episode(NeverEnding(), 0, True, 3)):
        with pytest.raises(RuntimeError, match="agent in use by another thread") as caught:
            call()
        refused.append(caught.value)
    thread.join()
    assert done["result"]["steps"] == 60 and len(refused) == 5
    assert_usable(agent, 4)
    inner = []

    def from_inside(action):
        try:
            agent.act(np.full(4, 0.5))
        except RuntimeError as e:
            inner.append(str(e))

    agent.run_episode(Slow(2, from_inside), 0)
    assert len(inner) == 2 and "agent in use by this thread" in inner[0]


class SlowSequence:
    """A state as a Python sequence whose items take a while (sleeping lets other threads
    run while the agent reads it)."""

    def __init__(self, width):
        self.width = width

    def __len__(self):
        return self.width

    def __getitem__(self, i):
        if i >= self.width:
            raise IndexError(i)
        time.sleep(0.02)
        return 0.5


def test_calls_while_another_thread_reads_its_arguments_are_not_a_bare_already_borrowed():
    agent = small_agent()
    outcomes = []

    def other():
        time.sleep(0.01)
        for call in (lambda: agent.act(np.full(4, 0.5)), lambda: agent.node_count,
                     lambda: agent.epsilon, lambda: agent.q_values(np.full(4, 0.5)),
                     lambda: agent.learn(np.full(4, 0.5), 0, 0.5, np.full(4, 0.5), True)):
            try:
                call()
                outcomes.append("ran")
            except RuntimeError as e:
                outcomes.append(str(e))

    for reading in (lambda: agent.act(SlowSequence(4)), lambda: agent.greedy(SlowSequence(4)),
                    lambda: agent.begin_episode(SlowSequence(4))):
        outcomes.clear()
        thread = threading.Thread(target=other)
        thread.start()
        reading()
        thread.join()
        assert len(outcomes) == 5
        # The agent is not borrowed while Python code reads the arguments: the other
        # thread's calls run.
        assert outcomes == ["ran"] * 5, outcomes
    assert_usable(agent, 4)


class Sloppy(NeverEnding):
    """Returns `terminated` as it is given (a string, a number)."""

    def __init__(self, terminated):
        super().__init__(terminated=terminated)


@pytest.mark.parametrize(
    "kwargs, error, message",
    [
        ({"episodes": -1}, ValueError, r"episodes = -1 must be an integer >= 0"),
        ({"episodes": "3"}, TypeError, r"episodes must be an integer, got '3'"),
        ({"episodes": 1.5}, TypeError, r"episodes must be an integer, got 1.5"),
        ({"episodes": True}, TypeError, r"episodes must be an integer"),
        ({"episodes": 2, "eval_every": 0}, ValueError, r"eval_every = 0 must be a positive integer"),
        ({"episodes": 2, "eval_every": -1}, ValueError, r"eval_every = -1 must be a positive"),
        ({"episodes": 2, "eval_every": 1.5}, TypeError, r"eval_every must be an integer or None"),
        ({"episodes": 2, "max_env_steps": 0}, ValueError, r"max_env_steps = 0 must be a positive"),
        ({"episodes": 2, "eval_episodes": -1}, ValueError, r"eval_episodes = -1 must be an integer >= 0"),
        ({"episodes": 2, "seed": -1}, ValueError, r"seed = -1 must be an integer >= 0"),
        ({"episodes": 2, "max_episode_steps": 0}, ValueError, r"max_episode_steps = 0 must be"),
        ({"episodes": 2, "callbacks": [1]}, TypeError, r"callbacks must be a sequence of callables"),
        ({"episodes": 2, "progress": "no"}, TypeError, r"progress must be a bool"),
    ],
)
def test_train_checks_its_counts_and_names_them(kwargs, error, message):
    env = NeverEnding()
    agent = small_agent()
    before = agent.to_bytes()
    with pytest.raises(error, match=message):
        tdfalcon.train(agent, env, **{"progress": False, **kwargs})
    assert env.actions == [] and agent.to_bytes() == before


@pytest.mark.parametrize("terminated", ["False", 0, None])
def test_a_terminated_that_is_not_a_bool_is_a_type_error_in_train_as_in_run_episode(terminated):
    with pytest.raises(TypeError, match=r"terminated = .* expected a bool|bool"):
        small_agent().run_episode(Sloppy(terminated), 0)
    with pytest.raises(TypeError, match=r"env.step returned terminated = .*, expected a bool"):
        tdfalcon.train(small_agent(), Sloppy(terminated), 1, eval_episodes=0, progress=False)
    with pytest.raises(TypeError, match=r"env.step returned terminated = .*, expected a bool"):
        tdfalcon.evaluate(small_agent(), Sloppy(terminated), 1)


# ---------------------------------------------------------------- schemas


def test_building_a_schema_is_linear_in_its_attributes_and_values():
    start = time.monotonic()
    tdfalcon.Schema([(f"x{i}", None) for i in range(200_000)], ["a"])
    tdfalcon.Schema([("c", [f"v{i}" for i in range(200_000)])], ["a"])
    tdfalcon.SpaceEncoder(spaces.Box(0.0, 1.0, (200_000,)))
    # Quadratic, these took minutes; linear, about a second.
    assert time.monotonic() - start < 20


@pytest.mark.parametrize("name", ["THEN", "then", "If", "AND", "REWARD", "true", "in", "IN"])
def test_rule_keywords_cannot_name_values_or_attributes(name):
    with pytest.raises(ValueError, match=f"`{name}` is a keyword of the rule language"):
        tdfalcon.Schema([("x", [name, "b"])], ["a"])
    with pytest.raises(ValueError, match=f"`{name}` is a keyword"):
        tdfalcon.Schema([(name, None)], ["a"])
    with pytest.raises(ValueError, match=f"`{name}` is a keyword"):
        tdfalcon.Schema([("x", None)], [name, "b"])


def test_a_dict_key_that_is_a_keyword_gets_a_name_rules_can_use():
    encoder = tdfalcon.SpaceEncoder(spaces.Dict({"in": spaces.Discrete(2), "then": spaces.Box(0, 1, (1,))}))
    assert encoder.names == ["in_k", "then_k"]


# ---------------------------------------------------------------- sweeps


def test_distinct_cell_names_never_share_a_folder():
    names = ["a/b", "a_b", "a%2Fb", "a\\b", "", ".", "..", "%", "a\0b", "cell", "x=1,y=2"]
    folders = [sweep_module._folder_name(n) for n in names]
    assert len(set(folders)) == len(names)
    for folder in folders:
        assert "/" not in folder and "\\" not in folder and "\0" not in folder
        assert folder not in ("", ".", "..")
    assert sweep_module._folder_name("x=1,y=2") == "x=1,y=2"


@pytest.fixture(scope="module")
def ray_local():
    ray = pytest.importorskip("ray")
    if not ray.is_initialized():
        ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield ray


SMALL_CELL = {"minefield": {"mines": 3}}


def test_a_sweep_whose_out_is_a_file_is_refused_before_any_task_runs(tmp_path, ray_local):
    out = tmp_path / "results"
    out.write_text("not a folder")
    marks = tmp_path / "marks"
    marks.mkdir()

    def mark(*task):
        open(os.path.join(str(marks), "ran"), "w").close()

    with pytest.raises(FileExistsError, match="sweep: the output folder .*results exists and is not a folder"):
        sweep_module.sweep({"a": SMALL_CELL}, runs=1, trials=200, schemes=["AV"], out=out, progress=False, before_run=mark)
    with pytest.raises(FileExistsError, match="gym_sweep: the output folder .*results exists and is not a folder"):
        sweep_module.gym_sweep("FrozenLake-v1", {"a": {}}, runs=1, episodes=1, out=out, progress=False,
                               before_run=mark)
    assert not (marks / "ran").exists()


def test_a_sweep_that_cannot_write_its_reports_keeps_its_results(tmp_path, ray_local):
    out = tmp_path / "results"
    blocker = str(out / sweep_module._folder_name("a/b"))

    def block(*task):
        # In the worker, once the folders were checked: the cell's folder becomes a file.
        if not os.path.exists(blocker):
            with open(blocker, "w") as f:
                f.write("in the way")

    cells = {"a/b": SMALL_CELL, "a_b": SMALL_CELL}
    with pytest.raises(sweep_module.SweepOutputError, match="every run finished") as caught:
        sweep_module.sweep(cells, runs=2, trials=200, schemes=["AV"], out=out, progress=False, before_run=block)
    result = caught.value.result
    assert set(result.runs) == {"a/b", "a_b"} and all(len(r) == 2 for r in result.runs.values())
    result.write(tmp_path / "elsewhere")
    assert sorted(os.listdir(tmp_path / "elsewhere")) == ["a%2Fb", "a_b"]


def test_ctrl_c_gets_out_of_a_sweep_within_a_second(ray_local):
    def slow(*task):
        time.sleep(60)

    interrupter = Interrupter(3.0)
    start = time.time()
    try:
        with pytest.raises(KeyboardInterrupt):
            sweep_module.sweep({"a": SMALL_CELL}, runs=2, trials=200, schemes=["AV"], progress=False,
                               before_run=slow)
        caught = time.time()
    finally:
        interrupter.cancel()
    assert interrupter.latency(caught) < 1.0 and caught - start < 30
