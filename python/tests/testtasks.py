"""Tasks for the Python package's tests: small enough for a debug build."""

import os
from dataclasses import dataclass, field

import numpy as np

import eant


class Line:
    """y = slope * x on a few points."""

    inputs = 1
    outputs = 1
    preset = {
        "output_activation": "linear",
        "generations": 3,
        "max_population": 4,
        "cmaes": {"max_fevals": 300},
    }

    @dataclass
    class Settings:
        points: int = field(default=9, metadata={"doc": "points fitted"})
        slope: float = 0.5

        def __post_init__(self):
            if self.points < 2:
                raise ValueError(f"points = {self.points}: at least 2")

    def __init__(self, settings, seed):
        self.xs = np.linspace(-1.0, 1.0, settings.points)
        self.slope = settings.slope

    def residuals(self, network):
        return np.array([network([x])[0] - self.slope * x for x in self.xs])

    def evaluate(self, network):
        return float(np.sum(self.residuals(network) ** 2))

    def report(self, network):
        return {"max_abs_error": float(np.max(np.abs(self.residuals(network))))}


class Reward(Line):
    """The line fitted as a reward to maximise, positive near the fit: its error (the
    reward's negative) is below 0 there."""

    maximize = True

    def evaluate(self, network):
        return 10.0 - float(np.sum(self.residuals(network) ** 2))


class Raises(Line):
    """Its simulator breaks."""

    def evaluate(self, network):
        raise ValueError("the simulator broke")


class GivesNan(Line):
    """Gives NaN."""

    def evaluate(self, network):
        return float("nan")


class GivesText(Line):
    """Gives a string."""

    def evaluate(self, network):
        return "fine"


_failed = False


class FailsOnceInWorkers(Line):
    """Raises on its first evaluation in a process with EANT_TEST_FAIL_ONCE set."""

    name = "fails_once"

    def evaluate(self, network):
        global _failed
        if os.environ.get("EANT_TEST_FAIL_ONCE") and not _failed:
            _failed = True
            raise RuntimeError("injected failure")
        return super().evaluate(network)


class Pendulum(eant.GymTask):
    """Gymnasium's Pendulum-v1."""

    env_id = "Pendulum-v1"


class BalancedNoVel(eant.GymTask):
    """CartPole-v1 without its speeds, ended by a short success test."""

    env_id = "CartPole-v1"
    masked = (1, 3)
    preset = {"output_activation": "tanh", "generations": 5, "max_population": 2,
              "runs_per_individual": 1, "cmaes": {"sigma0": 1.0, "max_fevals": 400}}

    @dataclass
    class Settings(eant.GymTask.Settings):
        episodes: int = 2
        heldout_episodes: int = 5
        success_episodes: int = 3
        success_bar: float = 30.0
