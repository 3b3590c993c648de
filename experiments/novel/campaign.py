"""The velocity-masked comparison's runs: every method of a task on some seeds, each run
by run.py in its own process (a core each), skipping the runs already done.

    python experiments/novel/campaign.py TASK --seeds 101-103 [--methods eant,ff4] \\
        [--sigmas 0.3,1,3] [--jobs 2] [--out experiments/results/novel]

A method is EANT (its preset, `<task>-eant.toml`) or CMA-ES on a fixed topology
(`<task>-fixed.toml` with `initial_hidden` and `initial_recurrence` set): `ffH` is the
feed-forward network with H tanh hidden neurons, `recH` the same with a self-loop on
every hidden neuron (with H = 0, on every output). A fixed method runs once per σ₀ of
`--sigmas`; EANT runs with its preset's. Runs land in OUT/TASK/METHOD[-sSIGMA]/sSEED.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

HERE = Path(__file__).resolve().parent
PRESETS = {
    "CartPoleNoVel": "cartpole",
    "PendulumNoVel": "pendulum",
    "MountainCarContinuousNoVel": "mountaincar",
    "LunarLanderContinuousNoVel": "lunarlander",
}
FIXED = {f"{kind}{h}": (h, rec) for h in (0, 4, 8) for kind, rec in (("ff", "none"), ("rec", "self"))}


def seeds_of(text: str) -> list[int]:
    seeds: list[int] = []
    for part in text.split(","):
        first, _, last = part.partition("-")
        seeds.extend(range(int(first), int(last or first) + 1))
    return seeds


def runs(task: str, methods: list[str], sigmas: list[str], seeds: list[int], out: Path):
    stem = PRESETS[task]
    for method in methods:
        if method == "eant":
            variants = [("eant", HERE / f"{stem}-eant.toml", [])]
        elif method in FIXED:
            hidden, recurrence = FIXED[method]
            sets = [f"initial_hidden={hidden}", f'initial_recurrence="{recurrence}"']
            variants = [(f"{method}-s{s}", HERE / f"{stem}-fixed.toml",
                         [*sets, f"cmaes.sigma0={s}"]) for s in sigmas]
        elif (HERE / f"{stem}-{method}.toml").exists():  # a labelled variant's preset
            variants = [(method, HERE / f"{stem}-{method}.toml", [])]
        else:
            raise SystemExit(f"unknown method {method!r}: eant, {', '.join(FIXED)} or a preset")
        for name, config, sets in variants:
            for seed in seeds:
                yield out / task / name / f"s{seed}", config, sets, seed


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("task", choices=sorted(PRESETS))
    parser.add_argument("--seeds", required=True)
    parser.add_argument("--methods", default="eant," + ",".join(FIXED))
    parser.add_argument("--sigmas", default="0.3,1,3")
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--out", type=Path, default=HERE.parent / "results" / "novel")
    args = parser.parse_args()

    todo = [r for r in runs(args.task, args.methods.split(","), args.sigmas.split(","),
                            seeds_of(args.seeds), args.out)
            if not (r[0] / "env_run.json").exists()]

    def one(run) -> int:
        folder, config, sets, seed = run
        folder.mkdir(parents=True, exist_ok=True)
        command = [sys.executable, str(HERE / "run.py"), args.task, str(config),
                   "--seed", str(seed), "--out", str(folder)]
        command += [f"--set={s}" for s in sets]
        with open(folder.parent / f"s{seed}.log", "w") as log:
            done = subprocess.run(command, stdout=log, stderr=subprocess.STDOUT)
        print(f"{folder}: exit {done.returncode}", flush=True)
        return done.returncode

    with ThreadPoolExecutor(args.jobs) as pool:
        failed = sum(code != 0 for code in pool.map(one, todo))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
