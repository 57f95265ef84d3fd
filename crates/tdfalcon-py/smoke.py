"""Smoke test of an installed tdfalcon wheel, run where no Rust toolchain is on the PATH:
the paper's rules on the minefield, a learning episode, a save and load, and one short run of
the paper's experiment, each checked against what it must give."""

import pathlib
import shutil
import sys
import tempfile

import numpy as np

import tdfalcon

for tool in ("cargo", "rustc"):
    if shutil.which(tool):
        sys.exit(f"smoke test: {tool} is on the PATH ({shutil.which(tool)}); it must run without Rust")

agent = tdfalcon.TDFalcon(preset="default", seed=1)
inserted = agent.insert_rules(tdfalcon.rules_text("p1"))["committed"]
assert inserted == 8 and agent.node_count == 8, (inserted, agent.node_count)

env = tdfalcon.MinefieldEnv()
result = tdfalcon.run_episode(agent, env, seed=3)
assert result["steps"] >= 1 and result["outcome"] in ("success", "mine", "timeout"), result

with tempfile.TemporaryDirectory() as folder:
    path = pathlib.Path(folder) / "agent.falcon"
    agent.save(path)
    loaded = tdfalcon.TDFalcon.load(path)
    assert loaded.to_bytes() == agent.to_bytes()
    obs = np.full(agent.state_width, 0.5)
    assert np.array_equal(loaded.q_values(obs), agent.q_values(obs))

a = tdfalcon._tdfalcon.minefield_run({}, "P1-AV", 0, trials=200)
b = tdfalcon._tdfalcon.minefield_run({}, "P1-AV", 0, trials=200)
assert a == b and a["trial"][-1] == 200 and 0.0 <= a["success_rate"][-1] <= 1.0, a
print(f"smoke test: tdfalcon {tdfalcon.__version__} from {pathlib.Path(tdfalcon.__file__).parent}: "
      f"{inserted} rule nodes, episode of {result['steps']} steps ({result['outcome']}), "
      f"P1-AV success over trials 1-200: {a['success_rate'][-1]:.2f}")
