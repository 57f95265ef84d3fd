#!/usr/bin/env python3
"""Ray Tune search of TD-FALCON's state vigilance, learning rate and reward vigilance on the
minefield (one scheme, AV by default) with the ASHA early-stopping scheduler.

usage: scripts/tune_vigilance.py [--samples N] [--runs R] [--max-trials T] [--preset P]
                                 [--scheme S] [--address A] [--seed SEED]

A Tune trial is one configuration. It reports after 250, 500, 1000, ... up to --max-trials
minefield trials the mean success rate of the last checkpoint window (200 trials) over --runs
runs; ASHA stops the configurations that trail at each of those rungs. Every report is a run
made by the `tdfalcon experiment` code (`tdfalcon._tdfalcon.minefield_run`): a run of T
trials starts with the same fields as a run of T/2 trials, so the reports of one
configuration are one learning curve, each rung redone from the start (about twice the cost
of running straight through, paid only by the configurations that get that far).

The best configuration is then run again, beside the preset's defaults, on runs with other
seeds (--seed + 1000: seeds the search never saw), and both are printed with the commands
that reproduce them with the binary. Needs `pip install 'crates/tdfalcon-py[ray]'`.
"""
import argparse
import statistics
import sys

import ray
from ray import tune
from ray.tune.schedulers import ASHAScheduler

from tdfalcon import _tdfalcon


def config_of(preset, params):
    """The experiment config of one point of the search."""
    return {
        "preset": preset,
        "agent": {
            "td": {"learning_rate": params["learning_rate"]},
            "state": {"vigilance": params["state_vigilance"]},
            "reward": {"vigilance": params["reward_vigilance"]},
        },
    }


def final_success(config, scheme, runs, trials, seed):
    """Mean over `runs` runs of the success rate of the last checkpoint window."""
    finals = [_tdfalcon.minefield_run(config, scheme, r, trials=trials, seed=seed)["success_rate"][-1]
              for r in range(runs)]
    return statistics.fmean(finals), finals


def rungs(max_trials, first=250):
    out, t = [], first
    while t < max_trials:
        out.append(t)
        t *= 2
    return out + [max_trials]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--samples", type=int, default=24, help="configurations tried")
    ap.add_argument("--runs", type=int, default=3, help="runs averaged per report")
    ap.add_argument("--max-trials", type=int, default=3000)
    ap.add_argument("--preset", default="default")
    ap.add_argument("--scheme", default="AV")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--check-runs", type=int, default=8, help="runs of the final comparison")
    ap.add_argument("--address", help="Ray cluster (auto, ray://HOST:PORT); default: this machine")
    a = ap.parse_args()

    _tdfalcon.minefield_experiment({"preset": a.preset})  # a bad preset fails here
    steps = rungs(a.max_trials)

    def trainable(params):
        config = config_of(a.preset, params)
        for trials in steps:
            mean, _ = final_success(config, a.scheme, a.runs, trials, a.seed)
            tune.report({"success": mean, "trials": trials})

    if a.address is None:
        ray.init(address="local", include_dashboard=False, log_to_driver=False)
    else:
        ray.init(address=a.address, log_to_driver=False)
    space = {
        "state_vigilance": tune.uniform(0.0, 0.9),
        "learning_rate": tune.loguniform(0.05, 1.0),
        "reward_vigilance": tune.uniform(0.0, 0.9),
    }
    scheduler = ASHAScheduler(time_attr="trials", max_t=a.max_trials, grace_period=steps[0],
                              reduction_factor=2)
    tuner = tune.Tuner(
        tune.with_resources(trainable, {"cpu": 1}),
        param_space=space,
        tune_config=tune.TuneConfig(metric="success", mode="max", scheduler=scheduler,
                                    num_samples=a.samples,
                                    search_alg=tune.search.BasicVariantGenerator(random_state=a.seed)),
        run_config=tune.RunConfig(verbose=1),
    )
    results = tuner.fit()
    best = results.get_best_result(metric="success", mode="max", scope="last")
    stopped = sum(1 for r in results if r.metrics.get("trials", 0) < a.max_trials)
    print(f"\n{len(results)} configurations, {stopped} stopped early by ASHA")
    print(f"best in the search: {best.config} -> {100 * best.metrics['success']:.1f} % "
          f"(mean of {a.runs} runs at trial {best.metrics['trials']})")

    check_seed = a.seed + 1000
    default_config = {"preset": a.preset}
    # Rounded as printed, so that the command below makes the same runs.
    b = {k: round(v, 4) for k, v in best.config.items()}
    best_config = config_of(a.preset, b)
    for name, config in [("default", default_config), ("best", best_config)]:
        mean, finals = final_success(config, a.scheme, a.check_runs, a.max_trials, check_seed)
        print(f"{name:8s} {100 * mean:5.1f} % over {a.check_runs} unseen runs "
              f"(finals {' '.join(f'{100 * f:.0f}' for f in finals)})")
    print("\nreproduce with the binary (config file with the best values):\n"
          f"  printf 'preset = \"{a.preset}\"\\n[agent]\\nlearning_rate = {b['learning_rate']:.4f}\\n"
          f"state = {{ vigilance = {b['state_vigilance']:.4f} }}\\n"
          f"reward = {{ vigilance = {b['reward_vigilance']:.4f} }}\\n' > best.toml\n"
          f"  target/release/tdfalcon experiment --config best.toml --schemes {a.scheme} "
          f"--runs {a.check_runs} --trials {a.max_trials} --seed {check_seed} --out /tmp/best")
    return 0


if __name__ == "__main__":
    sys.exit(main())
