"""One run of the velocity-masked comparison (EXPERIMENTS.md): a task of
examples/python/novel.py under a config, in this process, with every env step counted.

    python experiments/novel/run.py TASK CONFIG --seed S --out DIR [--set KEY=VALUE ...]

The run is `eant.run` on one thread, so every evaluation is this process's and its
StepTrace counts them all: each evaluation's env steps (failed episodes end early, so
a count of evaluations would not do). Held-out episodes steer nothing (selection reads
the fitting return alone), so they are not counted; they are scored after the run, for
the best network so far at each checkpoint of env steps, into DIR/env_trace.jsonl, and
DIR/env_run.json sums the run up: env steps, evaluations, wall time, the champion's
held-out return and the env steps at which the best so far first held the task's bar.
`--set` overrides a config key (dotted: `cmaes.sigma0=0.5`), for the baselines' sweeps.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import tomllib
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parents[1] / "examples" / "python"))

import eant  # noqa: E402
import novel  # noqa: E402
from eant.gym import StepTrace  # noqa: E402
from summary import steps_to_level  # noqa: E402

# The bars on the held-out average (CartPole: every episode, i.e. 500).
BARS = {
    "CartPoleNoVel": 500.0,
    "PendulumNoVel": -180.0,
    "MountainCarContinuousNoVel": 93.0,
    "LunarLanderContinuousNoVel": 150.0,
}


def repo_relative(path: Path) -> str:
    """A path as the repository names it, where it lies inside; else as given."""
    try:
        return str(path.resolve().relative_to(HERE.parents[1]))
    except ValueError:
        return str(path)


def parse_value(text: str):
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def with_overrides(config: dict, sets: list[str]) -> dict:
    for item in sets:
        key, _, text = item.partition("=")
        if not key or not _:
            raise SystemExit(f"--set {item!r}: expected KEY=VALUE")
        table, *path = key.split(".")
        place = config
        for part in [table, *path][:-1]:
            place = place.setdefault(part, {})
        place[([table, *path])[-1]] = parse_value(text)
    return config


def heldout(task, genome_json: str) -> tuple[float, float]:
    """The network's average and lowest return over the held-out episodes."""
    network = eant.from_json(genome_json)
    returns = [task.episode(network, seed)[0] for seed in task.heldout_seeds]
    return float(np.mean(returns)), float(np.min(returns))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("task", choices=sorted(BARS))
    parser.add_argument("config", type=Path)
    parser.add_argument("--seed", type=int, required=True)
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--set", action="append", default=[], dest="sets")
    args = parser.parse_args()

    task_class = getattr(novel, args.task)
    config = with_overrides(tomllib.loads(args.config.read_text()), args.sets)
    trace = StepTrace()
    task_class.step_trace = trace
    started = time.perf_counter()
    result = eant.run(task_class, config, out=args.out, overwrite=True, seed=args.seed, threads=1)
    wall = time.perf_counter() - started
    task_class.step_trace = None

    settings = task_class.Settings(**config.get(task_class.__name__, {}))
    task = task_class(settings, seed=args.seed)
    bar = BARS[args.task]
    points = [*trace.points, trace.final_point()]
    # The run's result: the network that passed the success test, else the champion.
    solution = args.out / "solution.json"
    final = solution.read_text() if solution.exists() else result.champion.to_json()
    points[-1]["genome"] = final
    with open(args.out / "env_trace.jsonl", "w") as out:
        for point in points:
            point["heldout_return"], point["heldout_min"] = heldout(task, point["genome"])
            out.write(json.dumps(point) + "\n")
    reached = steps_to_level(points, trace.solved_at, bar)
    champion, champion_min = points[-1]["heldout_return"], points[-1]["heldout_min"]
    summary = {
        "task": args.task,
        "config": repo_relative(args.config),
        "sets": args.sets,
        "seed": args.seed,
        "env_steps": trace.env_steps,
        "test_env_steps": trace.test_steps,
        "evaluations": trace.evaluations,
        "solved_at_env_steps": trace.solved_at,
        "wall_seconds": round(wall, 2),
        "heldout_return": champion,
        "heldout_min": champion_min,
        "result": "solution.json" if solution.exists() else "champion.json",
        "champion_weights": len(eant.from_json(final).weights),
        "champion_neurons": eant.from_json(final).neurons,
        "champion_recurrent": eant.from_json(final).recurrent,
        "bar": bar,
        "env_steps_to_bar": None if reached == float("inf") else reached,
    }
    (args.out / "env_run.json").write_text(json.dumps(summary, indent=1) + "\n")
    print(json.dumps(summary))
    return 0


if __name__ == "__main__":
    sys.exit(main())
