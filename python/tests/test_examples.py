"""The committed champions of examples/python score what the README publishes, in eant
(GymTask's report) and in Gymnasium with numpy alone (examples/python/replay.py)."""

import json
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

import eant

REPO = Path(__file__).resolve().parents[2]
EXAMPLES = REPO / "examples" / "python"
sys.path.insert(0, str(EXAMPLES))

# (example module, class, env id, results folder, the published held-out return, the
# replay's flags for the task's observation)
PUBLISHED = [
    ("pendulum", "Pendulum", "Pendulum-v1", "pendulum", -158.28, ["--raw"]),
    ("lunar_lander", "LunarLander", "LunarLanderContinuous-v3", "lunar_lander", 229.55, ["--raw"]),
]


def replay(champion, env_id, flags):
    done = subprocess.run(
        [sys.executable, str(EXAMPLES / "replay.py"), str(champion), env_id, *flags],
        capture_output=True, text=True, timeout=600, check=True)
    return json.loads(done.stdout)["average_return"]


@pytest.mark.parametrize("module, cls, env_id, folder, published, flags", PUBLISHED)
def test_a_committed_champion_scores_its_published_return(
        module, cls, env_id, folder, published, flags):
    results = EXAMPLES / "results" / folder
    task_class = getattr(__import__(module), cls)
    config = tomllib.loads((results / "config.toml").read_text())
    settings = task_class.Settings(**config[cls])
    assert settings.heldout_episodes == 100
    task = task_class(settings, seed=config["seed"])
    champion = eant.load(results / "champion.json")
    heldout = task.report(champion)["heldout_return"]
    assert heldout == pytest.approx(published, abs=0.005)
    generations = (results / "generations.jsonl").read_text().splitlines()
    assert json.loads(generations[-1])["champion_heldout_return"] == pytest.approx(heldout, rel=1e-12)
    # Gymnasium itself with numpy's tanh: the same policy, to well within the print.
    assert replay(results / "champion.json", env_id, flags) == pytest.approx(heldout, abs=0.01)


NOVEL = REPO / "experiments" / "results" / "novel"
# The zoo's masked components of each task (its MaskVelocityWrapper's indices).
ZOO_MASKS = {
    "CartPoleNoVel": ("CartPole-v1", "1,3", []),
    "PendulumNoVel": ("Pendulum-v1", "2", []),
    "MountainCarContinuousNoVel": ("MountainCarContinuous-v0", "1", []),
    "LunarLanderContinuousNoVel": ("LunarLanderContinuous-v3", "2,3,5", ["--raw"]),
}
# Every committed run of the comparison: EANT's, its variants' and the baselines'.
NOVEL_RUNS = sorted(NOVEL.glob("*/*/s*/env_run.json"))
EANT_RUNS = [path for path in NOVEL_RUNS if path.parents[1].name == "eant"]


def test_every_task_of_the_comparison_has_its_committed_eant_runs():
    tasks = {path.parents[2].name for path in EANT_RUNS}
    assert "CartPoleNoVel" in tasks, NOVEL_RUNS
    for task in tasks:
        seeds = sorted(json.loads(p.read_text())["seed"] for p in NOVEL.glob(f"{task}/eant/s*/env_run.json"))
        assert seeds == [1, 2, 3, 4, 5], (task, seeds)


@pytest.mark.parametrize(
    "summary", NOVEL_RUNS, ids=lambda p: f"{p.parents[2].name}-{p.parents[1].name}-{p.parent.name}"
)
def test_a_committed_novel_result_scores_its_recorded_return_here_and_in_gymnasium(summary):
    import novel

    run = json.loads(summary.read_text())
    folder = summary.parent
    task_class = getattr(novel, run["task"])
    config = tomllib.loads((folder / "config.toml").read_text())
    task = task_class(task_class.Settings(**config[run["task"]]), seed=run["seed"])
    result = folder / run["result"]
    heldout = task.report(eant.load(result))["heldout_return"]
    assert heldout == pytest.approx(run["heldout_return"], abs=1e-9)
    # The last trace line is the same network's, scored by run.py.
    last = json.loads((folder / "env_trace.jsonl").read_text().splitlines()[-1])
    assert last["heldout_return"] == pytest.approx(heldout, abs=1e-9)
    if summary not in EANT_RUNS:
        return
    # EANT's, in Gymnasium itself, with the zoo's masking written out and numpy's tanh.
    env_id, mask, flags = ZOO_MASKS[run["task"]]
    assert replay(result, env_id, ["--mask", mask, *flags]) == pytest.approx(heldout, abs=0.01)


def test_the_summary_finds_each_committed_runs_steps_to_its_bar_from_its_trace():
    sys.path.insert(0, str(REPO / "experiments" / "novel"))
    import summary

    for path in NOVEL_RUNS:
        run = json.loads(path.read_text())
        trace = path.parent / "env_trace.jsonl"
        found = summary.env_steps_to(trace, run["solved_at_env_steps"], run["bar"])
        recorded = run["env_steps_to_bar"]
        assert found == (recorded if recorded is not None else float("inf")), path
        # A lower level is held no later, and one above every return never.
        assert summary.env_steps_to(trace, run["solved_at_env_steps"], run["bar"] - 1) <= found
        assert summary.env_steps_to(trace, run["solved_at_env_steps"], 1e9) == float("inf")
