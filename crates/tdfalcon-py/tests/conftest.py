"""Shared fixtures: observations from real minefield trials; a sweep whose worker is killed."""

import os
import signal
import threading
import time

import numpy as np
import pytest

import tdfalcon

try:
    from hypothesis import HealthCheck, settings
except ImportError:  # the property tests skip themselves
    pass
else:
    # TDFALCON_HYPOTHESIS_PROFILE=thorough: 10 000 examples per property (a run of its own);
    # the default keeps CI fast.
    _quiet = [HealthCheck.too_slow, HealthCheck.data_too_large, HealthCheck.filter_too_much]
    settings.register_profile("ci", max_examples=200, deadline=None, suppress_health_check=_quiet)
    settings.register_profile("thorough", max_examples=10_000, deadline=None, suppress_health_check=_quiet)
    settings.load_profile(os.environ.get("TDFALCON_HYPOTHESIS_PROFILE", "ci"))


def collect_observations(count=200, seed=0):
    """Observations and masks met by a random walk over several fields (fixed seeds)."""
    env = tdfalcon.MinefieldEnv()
    rng = np.random.default_rng(seed)
    out = []
    trial = 0
    while len(out) < count:
        obs, info = env.reset(seed=50_000 + trial)
        trial += 1
        while len(out) < count:
            out.append((obs, info["action_mask"]))
            action = int(rng.choice(np.flatnonzero(info["action_mask"])))
            obs, _, terminated, truncated, info = env.step(action)
            if terminated or truncated:
                break
    return out


@pytest.fixture(scope="session")
def observations():
    return collect_observations()


def stall_first_attempt(marks, is_target):
    """A sweep's ``before_run`` hook: the first attempt of the task ``is_target`` picks writes
    its worker's pid to ``marks/pid`` and sleeps, to be killed; a later attempt leaves
    ``marks/second attempt``."""
    def hook(*task):
        if not is_target(*task):
            return
        pid_file = os.path.join(marks, "pid")
        if os.path.exists(pid_file):
            open(os.path.join(marks, "second attempt"), "w").close()
        else:
            with open(pid_file + ".tmp", "w") as f:
                f.write(str(os.getpid()))
            os.rename(pid_file + ".tmp", pid_file)
            time.sleep(120)
    return hook


@pytest.fixture
def sweep_with_a_killed_worker(tmp_path):
    """``run(is_target, sweep_with)``: runs ``sweep_with(before_run)`` in a thread with
    [`stall_first_attempt`]'s hook, kills the stalled worker, checks that Ray ran the task again
    and the sweep finished, and returns the sweep's result."""
    def run(is_target, sweep_with):
        hook = stall_first_attempt(str(tmp_path), is_target)
        out = {}
        thread = threading.Thread(target=lambda: out.update(result=sweep_with(hook)))
        thread.start()
        pid_file = tmp_path / "pid"
        deadline = time.monotonic() + 60
        while not pid_file.exists():
            assert time.monotonic() < deadline, "the first attempt never started"
            time.sleep(0.1)
        pid = int(pid_file.read_text())
        assert pid != os.getpid()
        os.kill(pid, signal.SIGKILL)
        thread.join(timeout=90)
        assert not thread.is_alive(), "the sweep did not finish after the worker was killed"
        assert (tmp_path / "second attempt").exists()
        return out["result"]
    return run
