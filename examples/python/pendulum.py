"""EANT on Gymnasium's Pendulum-v1: swing the pendulum up and hold it upright.

    pip install "./python[gym]"
    python examples/python/pendulum.py

The champion's average return over 100 held-out reset seeds is printed at the end (the
run's folder, pendulum-run/, holds its champion.json and the rest).
"""

import sys
from dataclasses import dataclass

import eant


class Pendulum(eant.GymTask):
    """Gymnasium's Pendulum-v1 (3 inputs, 1 output): the torque from the pendulum's angle and speed."""

    env_id = "Pendulum-v1"
    # The observation as Gymnasium gives it: cos θ, sin θ and the speed in rad/s. Scaled
    # onto [-1, 1] (the speed by its bound of 8), the speed near the bottom is too faint
    # for the start's small weights, and a quarter of the CMA-ES runs on the tuning seeds
    # settled on a controller that never pumps itself up; raw, none of those five did.
    scale_observations = False
    # EANT's generation 0 started from a 3-8-1 network (tanh, with biases): three CMA-ES
    # runs of up to 2,000 evaluations on its 41 weights, each evaluation 20 episodes.
    # More generations would grow it. Tuned on seeds 101-121; the README reports seed 1.
    preset = {
        "output_activation": "tanh",
        "initial_hidden": 8,
        "generations": 1,
        "cmaes": {"sigma0": 1.0, "max_fevals": 2000},
    }

    @dataclass
    class Settings(eant.GymTask.Settings):
        episodes: int = 20


if __name__ == "__main__":
    out = sys.argv[1] if len(sys.argv) > 1 else "pendulum-run"
    result = eant.run(Pendulum, out=out, overwrite=True)
    heldout = result.generations[-1]["champion_heldout_return"]
    print(f"Pendulum-v1: the champion's average return over 100 held-out episodes is {heldout:.1f}")
