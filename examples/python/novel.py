"""Gymnasium's control tasks with their velocities hidden, as the RL Baselines3 Zoo's
"NoVel" tasks hide them (its MaskVelocityWrapper): a controller must remember to act.

    python -m eant run --task examples/python/novel.py:CartPoleNoVel \\
        --config experiments/novel/cartpole-eant.toml --out runs/cartpole

| task | environment | hidden components | network |
|---|---|---|---|
| CartPoleNoVel | CartPole-v1 | 1 (cart speed), 3 (pole's angular speed) | 2 inputs, 2 outputs: the action is their argmax |
| PendulumNoVel | Pendulum-v1 | 2 (angular speed) | 2 inputs (cos, sin), 1 torque |
| MountainCarContinuousNoVel | MountainCarContinuous-v0 | 1 (speed) | 1 input (position), 1 force |
| LunarLanderContinuousNoVel | LunarLanderContinuous-v3 | 2, 3 (speeds), 5 (angular speed) | 5 inputs, 2 engines |

The hidden components are dropped from the network's inputs (the zoo sets them to 0;
an input that is always 0 would only add weights no search can use). Everything else
is GymTask's (docs/python.md): the fitting episodes' reset seeds come from the run's
seed, the 100 held-out episodes use the seeds 2^31 + k. `experiments/novel/run.py` runs
the comparison of EXPERIMENTS.md with these tasks.
"""

from dataclasses import dataclass

import eant


class CartPoleNoVel(eant.GymTask):
    """CartPole-v1 without its speeds: the cart's position and the pole's angle alone."""

    env_id = "CartPole-v1"
    masked = (1, 3)

    @dataclass
    class Settings(eant.GymTask.Settings):
        episodes: int = 5


class PendulumNoVel(eant.GymTask):
    """Pendulum-v1 without its angular speed: cos and sin of the angle alone."""

    env_id = "Pendulum-v1"
    masked = (2,)

    @dataclass
    class Settings(eant.GymTask.Settings):
        episodes: int = 20


class MountainCarContinuousNoVel(eant.GymTask):
    """MountainCarContinuous-v0 without its speed: the car's position alone."""

    env_id = "MountainCarContinuous-v0"
    masked = (1,)

    @dataclass
    class Settings(eant.GymTask.Settings):
        episodes: int = 5


class LunarLanderContinuousNoVel(eant.GymTask):
    """LunarLanderContinuous-v3 without its speeds: position, angle and leg contacts."""

    env_id = "LunarLanderContinuous-v3"
    masked = (2, 3, 5)
    # Its bounds (±10 on velocities that stay within about ±2) would shrink what is left
    # as well; the observation is already of order 1.
    scale_observations = False

    @dataclass
    class Settings(eant.GymTask.Settings):
        episodes: int = 10
