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
