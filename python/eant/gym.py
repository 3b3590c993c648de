"""`GymTask`: a Gymnasium environment as an eant task.

A subclass names its environment (`env_id`, or `make_env()` for a factory); the task
then reads the network's shape from the environment's spaces, and its fitness is the
average return over `Settings.episodes` episodes. Everything is stated once, here:

* observation -> inputs: a `Box` observation with finite bounds is mapped affinely onto
  [-1, 1] per component (a component with an infinite bound is passed as it is); with
  `scale_observations = False`, every component is passed as it is (for bounds far
  wider than the values, as LunarLander's ±10 on velocities that stay within ±2);
  override `observation(obs)` to change it. `masked = (i, ...)`: those components are
  hidden from the network, as the RL Zoo's MaskVelocityWrapper hides the velocities
  (which sets them to 0); here they are dropped, so the network has no input that is
  always 0.
* outputs -> action: for a `Box` action, output o in [-1, 1] is mapped affinely onto the
  box and clipped to it; for a `Discrete` action, the argmax of the outputs.
* reset seeds: the fitting episodes' seeds are drawn from the run's seed (splitmix64,
  below [2^31)); the held-out episodes use the seeds 2^31 + k, so no held-out episode is
  ever fitted, and every run is scored on the same held-out episodes.
* success test (`success_episodes` > 0): a candidate whose fitting return reaches
  `success_bar` plays `success_episodes` more episodes (seeds from the run's seed, apart
  from the fitting ones and below 2^31); an average at or above the bar there solves
  the task and ends the run (with `success_every_episode`, every episode must reach
  the bar, and the test stops at the first that does not). Its steps steer the search,
  so they are counted.
* env steps: this process's steps of `evaluate` and of the held-out report are counted
  (`env_steps`, `heldout_env_steps`); a `StepTrace` on the class records the best
  fitting return so far against them.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

HELDOUT_SEED_BASE = 2**31
_MASK64 = (1 << 64) - 1


def splitmix64(state: int) -> int:
    """One output of splitmix64 for `state` (Steele et al.), defined to the bit."""
    z = (state + 0x9E3779B97F4A7C15) & _MASK64
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & _MASK64
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & _MASK64
    return z ^ (z >> 31)


def fitting_seeds(seed: int, episodes: int) -> list[int]:
    """The reset seeds of a run's fitting episodes: below 2^31, from the run's seed."""
    return [splitmix64((seed << 20) + k) % HELDOUT_SEED_BASE for k in range(episodes)]


def success_seeds(seed: int, episodes: int) -> list[int]:
    """The reset seeds of a run's success test: below 2^31, apart from the fitting ones."""
    return [splitmix64((seed << 20) + (1 << 19) + k) % HELDOUT_SEED_BASE for k in range(episodes)]


def heldout_seeds(episodes: int) -> list[int]:
    """The reset seeds of the held-out episodes, the same for every run."""
    return [HELDOUT_SEED_BASE + k for k in range(episodes)]


class StepTrace:
    """The best fitting return so far against the env steps spent, in this process.

    Set `Task.step_trace = StepTrace()` before a run in process (`eant.run` with one
    thread): every evaluation of every instance of the class is counted, in order.
    `points` holds one entry per checkpoint of env steps (1, 2, 3 and 5 x 10^k from
    `first`), each with the best network so far as eant-genome/1 JSON; `improvements`
    holds (env steps, evaluations, return) of every new best. A network that passes the
    success test stays the best from then on (the run ends with it).
    """

    def __init__(self, first: int = 1000):
        self.first = first
        self.env_steps = 0
        self.test_steps = 0
        self.solved_at: int | None = None
        self.evaluations = 0
        self.best_return = -float("inf")
        self.best_genome: str | None = None
        self.points: list[dict[str, Any]] = []
        self.improvements: list[tuple[int, int, float]] = []
        self._next = first

    @staticmethod
    def checkpoints_after(value: int, first: int) -> int:
        """The next checkpoint above `value`: 1, 2, 3, 5 x 10^k, at least `first`."""
        scale = 1
        while True:
            for m in (1, 2, 3, 5):
                mark = m * scale
                if mark >= first and mark > value:
                    return mark
            scale *= 10

    def record(self, steps: int, value: float, network: Any) -> None:
        before = self.env_steps
        self.env_steps += steps
        self.evaluations += 1
        # A checkpoint passed during this evaluation holds what was best before it.
        while self.env_steps >= self._next and self.best_genome is not None:
            self._point(self._next, before, self.evaluations - 1)
            self._next = self.checkpoints_after(self._next, self.first)
        if value > self.best_return and self.solved_at is None:
            self.best_return = value
            self.best_genome = network.to_json()
            self.improvements.append((self.env_steps, self.evaluations, value))
        if self.env_steps >= self._next:  # the very first evaluation passed checkpoints
            self._next = self.checkpoints_after(self.env_steps, self.first)

    def record_test(self, steps: int, passed: bool, network: Any) -> None:
        """A success test's steps (they steer the search, so they count); the network
        that passed it is the run's result from then on."""
        before = self.env_steps
        self.env_steps += steps
        self.test_steps += steps
        while self.env_steps >= self._next and self.best_genome is not None:
            self._point(self._next, before, self.evaluations)
            self._next = self.checkpoints_after(self._next, self.first)
        if passed and self.solved_at is None:
            self.solved_at = self.env_steps
            self.best_genome = network.to_json()

    def _point(self, mark: int, steps: int, evaluations: int) -> None:
        self.points.append({"checkpoint": mark, "env_steps": steps,
                            "evaluations": evaluations,
                            "return": self.best_return, "genome": self.best_genome})

    def final_point(self) -> dict[str, Any]:
        """The best so far at the end of the run."""
        return {"checkpoint": None, "env_steps": self.env_steps,
                "evaluations": self.evaluations, "return": self.best_return,
                "genome": self.best_genome}


class GymTask:
    """A Gymnasium environment: fitness is the average return over the fitting episodes."""

    #: The environment's id for `gymnasium.make`; or override `make_env`.
    env_id: str | None = None
    #: Keyword arguments for `gymnasium.make`.
    env_kwargs: dict[str, Any] = {}
    #: Returns are maximised: the engine minimises their negative.
    maximize = True
    #: Map finite observation bounds onto [-1, 1]; False: the observation as it is.
    scale_observations = True
    #: Observation components hidden from the network (dropped from its inputs).
    masked: tuple[int, ...] = ()
    #: Engine settings for this task: tanh outputs cover an action box exactly.
    preset: dict[str, Any] = {"output_activation": "tanh"}
    #: A `StepTrace` to record this process's evaluations in, or None.
    step_trace: StepTrace | None = None

    @dataclasses.dataclass
    class Settings:
        """Episodes and seeds of a Gymnasium task."""

        episodes: int = dataclasses.field(
            default=5, metadata={"doc": "episodes per evaluation, each from its own reset seed"}
        )
        heldout_episodes: int = dataclasses.field(
            default=100, metadata={"doc": "held-out episodes of the report (seeds 2^31 + k)"}
        )
        success_episodes: int = dataclasses.field(
            default=0,
            metadata={"doc": "episodes of the success test that ends a run; 0: no test"},
        )
        success_bar: float = dataclasses.field(
            default=0.0,
            metadata={"doc": "the average return that passes the success test"},
        )
        success_every_episode: bool = dataclasses.field(
            default=False,
            metadata={
                "doc": "the test needs every episode at the bar, not their average, and"
                " stops at the first below it"
            },
        )

        def __post_init__(self) -> None:
            if not 1 <= self.episodes <= 10_000:
                raise ValueError(f"episodes = {self.episodes} is outside [1, 10000]")
            if not 0 <= self.heldout_episodes <= 100_000:
                raise ValueError(
                    f"heldout_episodes = {self.heldout_episodes} is outside [0, 100000]"
                )
            if not 0 <= self.success_episodes <= 10_000:
                raise ValueError(
                    f"success_episodes = {self.success_episodes} is outside [0, 10000]"
                )
            if not np.isfinite(self.success_bar):
                raise ValueError(f"success_bar = {self.success_bar} is not a finite number")

    def __init__(self, settings: Any = None, seed: int = 1):
        import gymnasium

        self.gymnasium = gymnasium
        self.settings = settings if settings is not None else type(self).Settings()
        self.env = self.make_env()
        self._read_spaces()
        self.fitting_seeds = fitting_seeds(seed, self.settings.episodes)
        self.heldout_seeds = heldout_seeds(self.settings.heldout_episodes)
        self.success_seeds = success_seeds(seed, self.settings.success_episodes)
        if not self.success_seeds:
            self.success_test = None  # no test: the engine then asks for none
        # The fitting returns of the latest evaluations, by weights, for the test's gate.
        self._fitted: dict[bytes, float] = {}
        self.env_steps = 0
        self.heldout_env_steps = 0

    def make_env(self) -> Any:
        if self.env_id is None:
            raise TypeError(f"{type(self).__name__} names no env_id and has no make_env()")
        return self.gymnasium.make(self.env_id, **self.env_kwargs)

    def _read_spaces(self) -> None:
        spaces = self.gymnasium.spaces
        obs_space = self.env.observation_space
        if not isinstance(obs_space, spaces.Box) or len(obs_space.shape) != 1:
            raise TypeError(f"GymTask reads a 1-D Box observation, not {obs_space}")
        low = np.asarray(obs_space.low, dtype=np.float64)
        high = np.asarray(obs_space.high, dtype=np.float64)
        finite = np.isfinite(low) & np.isfinite(high) & (high > low)
        if not type(self).scale_observations:
            finite = np.zeros_like(finite)
        low, high = np.where(finite, low, -1.0), np.where(finite, high, 1.0)
        masked = list(type(self).masked)
        if any(not 0 <= i < obs_space.shape[0] for i in masked) or len(set(masked)) != len(masked):
            raise TypeError(f"masked = {type(self).masked} is not a set of indices of {obs_space}")
        self._kept = np.array([i for i in range(obs_space.shape[0]) if i not in masked])
        self._obs_centre = np.where(finite, (high + low) / 2, 0.0)[self._kept]
        self._obs_scale = np.where(finite, 2.0 / (high - low), 1.0)[self._kept]
        action_space = self.env.action_space
        if isinstance(action_space, spaces.Discrete):
            self._discrete = True
            self.outputs = int(action_space.n)
        elif isinstance(action_space, spaces.Box) and len(action_space.shape) == 1:
            self._discrete = False
            self._act_low = np.asarray(action_space.low, dtype=np.float64)
            self._act_high = np.asarray(action_space.high, dtype=np.float64)
            self.outputs = int(action_space.shape[0])
        else:
            raise TypeError(f"GymTask acts in a Discrete or 1-D Box space, not {action_space}")
        self.inputs = len(self._kept)

    def observation(self, obs: Any) -> np.ndarray:
        """The network's inputs for an observation (see the module's doc)."""
        kept = np.asarray(obs, dtype=np.float64)[self._kept]
        return (kept - self._obs_centre) * self._obs_scale

    def action(self, outputs: np.ndarray) -> Any:
        """The action for the network's outputs (see the module's doc)."""
        if self._discrete:
            return int(np.argmax(outputs))
        low, high = self._act_low, self._act_high
        return np.clip(low + (outputs + 1.0) * 0.5 * (high - low), low, high)

    def episode(self, network: Any, seed: int) -> tuple[float, int]:
        """One episode from reset seed `seed`: its return and its steps."""
        obs, _ = self.env.reset(seed=seed)
        network.reset()
        total, steps = 0.0, 0
        while True:
            action = self.action(network(self.observation(obs)))
            obs, reward, terminated, truncated, _ = self.env.step(action)
            total += float(reward)
            steps += 1
            if terminated or truncated:
                return total, steps

    def average_return(self, network: Any, seeds: list[int]) -> tuple[float, int]:
        returns, steps = [], 0
        for seed in seeds:
            r, n = self.episode(network, seed)
            returns.append(r)
            steps += n
        return float(np.mean(returns)) if returns else float("nan"), steps

    def every_episode_reaches(self, network: Any, seeds: list[int]) -> tuple[bool, int]:
        """Whether every episode's return reaches the success bar, and the env steps played
        to know it: none after the first that falls short."""
        steps = 0
        for seed in seeds:
            r, n = self.episode(network, seed)
            steps += n
            if r < self.settings.success_bar:
                return False, steps
        return True, steps

    def evaluate(self, network: Any) -> float:
        """The average return over the fitting episodes."""
        value, steps = self.average_return(network, self.fitting_seeds)
        self.env_steps += steps
        if self.step_trace is not None:
            self.step_trace.record(steps, value, network)
        if self.success_seeds:
            if len(self._fitted) >= 4096:
                self._fitted.clear()
            self._fitted[network.weights.tobytes()] = value
        return value

    def success_test(self, network: Any) -> tuple[bool, int] | None:
        """None below the bar on the fitting episodes; else whether the success episodes'
        average reaches it, and their env steps."""
        fitted = self._fitted.get(network.weights.tobytes())
        if fitted is None or fitted < self.settings.success_bar:
            return None
        if self.settings.success_every_episode:
            passed, steps = self.every_episode_reaches(network, self.success_seeds)
        else:
            value, steps = self.average_return(network, self.success_seeds)
            passed = value >= self.settings.success_bar
        self.env_steps += steps
        if self.step_trace is not None:
            self.step_trace.record_test(steps, passed, network)
        return passed, steps

    def report(self, network: Any) -> dict[str, Any]:
        """The average return over the fitting and over the held-out episodes."""
        fitted, _ = self.average_return(network, self.fitting_seeds)
        fields: dict[str, Any] = {"return": fitted}
        if self.step_trace is not None:  # the run's env steps so far, in process
            fields["env_steps"] = self.step_trace.env_steps
        if self.heldout_seeds:
            value, steps = self.average_return(network, self.heldout_seeds)
            self.heldout_env_steps += steps
            fields["heldout_return"] = value
            fields["heldout_episodes"] = len(self.heldout_seeds)
        return fields

    def fingerprint_extra(self) -> str:
        """The environment's code and spec, which the task's own source does not cover."""
        spec = getattr(self.env, "spec", None)
        try:
            spec_text = spec.to_json() if spec is not None else ""
        except Exception:  # a spec with arguments JSON cannot hold (a callable, say)
            spec_text = repr(spec)
        return f"gymnasium {self.gymnasium.__version__}\n{spec_text}"
