"""Cost of one Python step of TD-FALCON (``act`` then ``learn``) on the 18-wide minefield state.

    python scripts/bench_python_step.py

The agent first trains 300 minefield trials (about 30 nodes, as a trained agent has), then
``timeit`` times ``act`` + ``learn`` on one fixed transition, with and without action masks,
best of 5 repeats of 20 000 calls; and the fused ``step`` (``begin_episode`` once, then
``step`` into the same next state, which acts there and learns). Numbers depend on the
machine's load: say what it was.
"""

import timeit

import tdfalcon


def main() -> None:
    env = tdfalcon.MinefieldEnv()
    agent = tdfalcon.TDFalcon(seed=0)
    for s in range(300):
        tdfalcon.run_episode(agent, env, seed=s)
    obs, info = env.reset(seed=1000)
    nxt, _, _, _, info2 = env.step(2)
    mask, next_mask = info["action_mask"], info2["action_mask"]

    def with_masks():
        a = agent.act(obs, mask)
        agent.learn(obs, a, 0.0, nxt, False, next_action_mask=next_mask)

    def without_masks():
        a = agent.act(obs)
        agent.learn(obs, a, 0.0, nxt, False)

    def fused_step():
        agent.step(0.0, nxt, False, False, next_mask)

    agent.begin_episode(obs, mask)  # an episode that never ends: every `step` acts and learns
    n = 20_000
    for name, f in [("act + learn, int8 masks", with_masks), ("act + learn, no masks", without_masks),
                    ("act alone", lambda: agent.act(obs)), ("learn alone", lambda: agent.learn(obs, 1, 0.0, nxt, False)),
                    ("fused step, int8 mask", fused_step)]:
        best = min(timeit.repeat(f, number=n, repeat=5)) / n
        print(f"{name:25} {best * 1e6:6.2f} us  ({agent.node_count} nodes)")


if __name__ == "__main__":
    main()
