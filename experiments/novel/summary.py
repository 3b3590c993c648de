"""The velocity-masked comparison's table, from the runs' env_run.json files: per task and
method, the median over seeds of the env steps at which the best so far first held the
bar on the held-out episodes (a run that never did counts as beyond every budget), how
many runs did, and the medians of the final held-out return, env steps, evaluations and
wall time. `--level L` adds the median env steps at which the best so far first held an
average of L on the held-out episodes (a published score, say), read from env_trace.jsonl.

    python experiments/novel/summary.py [RESULTS=experiments/results/novel] [--seeds 1-5] [--level L]
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
from collections import defaultdict
from pathlib import Path

HERE = Path(__file__).resolve().parent


def median(values: list[float]) -> float:
    return statistics.median(values) if values else math.nan


def steps(value: float) -> str:
    if math.isinf(value):
        return "not reached"
    if math.isnan(value):
        return "-"
    return f"{value / 1e3:,.1f} k" if value < 1e6 else f"{value / 1e6:,.2f} M"


def steps_to_level(points, solved_at: int | None, level: float) -> float:
    """The env steps at which a run's best network so far first averaged `level` on the
    held-out episodes, from its trace points in order: a checkpoint's, or once a test has
    solved the task, the solver's (the last point) at the test's steps, since nothing after
    the test is the run's result; infinity if none did."""
    for point in points:
        mark = point["checkpoint"]
        after_solving = solved_at is not None and (mark is None or mark > solved_at)
        if point["heldout_return"] >= level:
            if not after_solving:
                return mark if mark is not None else point["env_steps"]
            if mark is None:
                return solved_at
    return math.inf


def env_steps_to(trace: Path, solved_at: int | None, level: float) -> float:
    """`steps_to_level` of a run's env_trace.jsonl."""
    points = (json.loads(line) for line in trace.read_text().splitlines())
    return steps_to_level(points, solved_at, level)


def rows(results: Path, seeds: set[int] | None, level: float | None = None):
    by_method: dict[tuple[str, str], list[dict]] = defaultdict(list)
    for path in sorted(results.glob("*/*/s*/env_run.json")):
        run = json.loads(path.read_text())
        if level is not None:
            run["env_steps_to_level"] = env_steps_to(
                path.parent / "env_trace.jsonl", run["solved_at_env_steps"], level)
        if seeds is None or run["seed"] in seeds:
            by_method[(run["task"], path.parent.parent.name)].append(run)
    for (task, method), runs in sorted(by_method.items()):
        to_bar = [r["env_steps_to_bar"] if r["env_steps_to_bar"] is not None else math.inf
                  for r in runs]
        row = {
            "task": task,
            "method": method,
            "runs": len(runs),
            "reached": sum(r["env_steps_to_bar"] is not None for r in runs),
            "median_env_steps_to_bar": median(to_bar),
            "median_heldout": median([r["heldout_return"] for r in runs]),
            "median_env_steps": median([r["env_steps"] for r in runs]),
            "median_evaluations": median([r["evaluations"] for r in runs]),
            "median_wall_seconds": median([r["wall_seconds"] for r in runs]),
            "seeds": sorted(r["seed"] for r in runs),
        }
        if level is not None:
            row["median_env_steps_to_level"] = median([r["env_steps_to_level"] for r in runs])
        yield row


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("results", nargs="?", type=Path,
                        default=HERE.parent / "results" / "novel")
    parser.add_argument("--seeds", default=None, help="e.g. 1-5")
    parser.add_argument("--level", type=float, default=None,
                        help="also the env steps to this held-out average")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    seeds = None
    if args.seeds:
        first, _, last = args.seeds.partition("-")
        seeds = set(range(int(first), int(last or first) + 1))
    table = list(rows(args.results, seeds, args.level))
    if args.json:
        print(json.dumps(table, indent=1))
        return
    extra = "" if args.level is None else f" env steps to {args.level:g} (median) |"
    print("| task | method | runs at the bar | env steps to the bar (median) |" + extra +
          " held-out return (median) | env steps | evaluations | wall (s) |")
    print("|---|---|---|---|" + ("---|" if extra else "") + "---|---|---|---|")
    for r in table:
        to_level = "" if args.level is None else f" {steps(r['median_env_steps_to_level'])} |"
        print(f"| {r['task']} | {r['method']} | {r['reached']}/{r['runs']} | "
              f"{steps(r['median_env_steps_to_bar'])} |{to_level} {r['median_heldout']:.2f} | "
              f"{steps(r['median_env_steps'])} | {r['median_evaluations']:,.0f} | "
              f"{r['median_wall_seconds']:.0f} |")


if __name__ == "__main__":
    main()
