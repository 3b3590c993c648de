"""GymTask: the network's shape from the spaces, the stated scalings, reset seeds from
the run's seed and disjoint from the held-out ones, and episodes that replay exactly."""

from dataclasses import dataclass

import numpy as np
import pytest

import eant
from eant.gym import HELDOUT_SEED_BASE, fitting_seeds, heldout_seeds, splitmix64
import testtasks


def zero_network(inputs, outputs):
    genes = []
    for o in range(outputs):
        genes.append({"neuron": {"id": o, "inputs": inputs, "activation": "tanh"}, "weight": 0.0})
        genes += [{"input": k, "weight": 0.1 * (k + 1) * (-1) ** o} for k in range(inputs)]
    import json
    return eant.from_json(json.dumps(
        {"format": "eant-genome/1", "inputs": inputs, "outputs": outputs, "genes": genes}))


def test_splitmix64_is_the_published_generator():
    # The first outputs of splitmix64 seeded with 0 (the reference implementation's).
    state, outputs = 0, []
    for _ in range(3):
        outputs.append(splitmix64(state))
        state = (state + 0x9E3779B97F4A7C15) & ((1 << 64) - 1)
    assert outputs == [0xE220A8397B1DCDAF, 0x6E789E6AA1B965F4, 0x06C45D188009454F]


def test_fitting_seeds_follow_the_run_seed_and_never_meet_the_heldout_ones():
    assert fitting_seeds(1, 5) == fitting_seeds(1, 5)
    assert fitting_seeds(1, 5) != fitting_seeds(2, 5)
    assert fitting_seeds(1, 3) == fitting_seeds(1, 5)[:3]
    assert all(s < HELDOUT_SEED_BASE for s in fitting_seeds(7, 1000))
    assert heldout_seeds(3) == [HELDOUT_SEED_BASE, HELDOUT_SEED_BASE + 1, HELDOUT_SEED_BASE + 2]


def test_pendulum_has_its_shape_and_scalings():
    task = testtasks.Pendulum(seed=1)
    assert (task.inputs, task.outputs, task.maximize) == (3, 1, True)
    # cos, sin in [-1, 1] stay; the angular velocity in [-8, 8] is divided by 8.
    np.testing.assert_allclose(task.observation([0.5, -0.5, 4.0]), [0.5, -0.5, 0.5])
    # Output -1..1 covers the torque box [-2, 2], clipped beyond it.
    np.testing.assert_allclose(task.action(np.array([0.5])), [1.0])
    np.testing.assert_allclose(task.action(np.array([3.0])), [2.0])
    np.testing.assert_allclose(task.action(np.array([-3.0])), [-2.0])

    class Unscaled(testtasks.Pendulum):
        scale_observations = False

    # Without scaling the observation is passed as it is.
    np.testing.assert_allclose(Unscaled(seed=1).observation([0.5, -0.5, 4.0]), [0.5, -0.5, 4.0])


def test_discrete_actions_are_the_argmax():
    class CartPole(eant.GymTask):
        env_id = "CartPole-v1"

    task = CartPole(seed=1)
    assert (task.inputs, task.outputs) == (4, 2)
    assert task.action(np.array([0.1, 0.7])) == 1
    # Infinite observation bounds are passed as they are.
    assert task.observation([0.0, 3.0, 0.0, -3.0])[1] == 3.0


def test_an_evaluation_replays_exactly_and_counts_its_steps():
    settings = testtasks.Pendulum.Settings(episodes=2)
    task = testtasks.Pendulum(settings, seed=5)
    network = zero_network(3, 1)
    first = task.evaluate(network)
    assert task.env_steps == 2 * 200
    assert task.evaluate(network) == first
    other = testtasks.Pendulum(settings, seed=6)
    assert other.evaluate(network) != first
    report = task.report(network)
    assert report["heldout_episodes"] == 100
    assert report["return"] == first
    assert task.heldout_env_steps == 100 * 200


def test_a_short_pendulum_run_reports_its_heldout_return(tmp_path):
    config = {"generations": 1, "max_population": 2, "cmaes": {"max_fevals": 40},
              "Pendulum": {"episodes": 1, "heldout_episodes": 3}}
    result = eant.run(testtasks.Pendulum, config, out=tmp_path / "p")
    last = result.generations[-1]
    assert -2000 < last["champion_heldout_return"] < 0
    assert last["champion_heldout_episodes"] == 3
    assert last["champion_return"] == pytest.approx(-last["best_error"])


class CartPoleNoVel(eant.GymTask):
    env_id = "CartPole-v1"
    masked = (1, 3)


def test_masked_components_are_dropped_from_the_inputs():
    task = CartPoleNoVel(seed=1)
    assert (task.inputs, task.outputs) == (2, 2)
    # Position (bound 4.8) and angle (bound 0.418 rad) scaled, the speeds gone.
    np.testing.assert_allclose(task.observation([2.4, 9.0, -0.2095, -9.0]), [0.5, -0.5], atol=1e-3)

    class Bad(eant.GymTask):
        env_id = "CartPole-v1"
        masked = (4,)

    with pytest.raises(TypeError, match="masked"):
        Bad(seed=1)


def test_the_step_trace_counts_every_evaluation_and_keeps_the_best_at_checkpoints():
    from eant.gym import StepTrace

    assert [StepTrace.checkpoints_after(v, 1000) for v in (0, 1000, 2500, 4999, 5000)] == [
        1000, 2000, 3000, 5000, 10000]
    trace = StepTrace(first=1000)
    nets = [zero_network(2, 2) for _ in range(3)]
    trace.record(600, 10.0, nets[0])
    trace.record(600, 5.0, nets[1])     # crosses 1,000: the best before it, 10.0
    trace.record(1000, 20.0, nets[2])   # crosses 2,000: still 10.0 before it
    trace.record_test(900, False, nets[2])  # a test's steps count: crosses 3,000
    assert trace.env_steps == 3100 and trace.evaluations == 3 and trace.test_steps == 900
    assert [(p["checkpoint"], p["return"]) for p in trace.points] == [
        (1000, 10.0), (2000, 10.0), (3000, 20.0)]
    assert trace.improvements == [(600, 1, 10.0), (2200, 3, 20.0)]
    trace.record_test(100, True, nets[1])
    assert trace.solved_at == 3200
    trace.record(100, 99.0, nets[0])  # after solving, the solver stays the result
    assert trace.final_point()["return"] == 20.0


def test_a_success_test_ends_the_run_and_its_solver_is_kept(tmp_path):
    from eant.gym import StepTrace

    Balanced = testtasks.BalancedNoVel
    Balanced.step_trace = trace = StepTrace()
    try:
        result = eant.run(Balanced, out=tmp_path / "b", seed=3)
    finally:
        Balanced.step_trace = None
    last = result.generations[-1]
    assert last["solved"] is True and last["tests"]["steps"] > 0
    assert len(result.generations) < 5, "the run ended when a test passed"
    assert trace.solved_at is not None and trace.test_steps == last["tests"]["steps"]
    solver = eant.load(tmp_path / "b" / "solution.json")
    task = Balanced(seed=3)
    assert task.evaluate(solver) >= 30.0
    assert task.average_return(solver, task.success_seeds)[0] >= 30.0
    # The test's seeds are the run's own, apart from the fitting ones.
    assert not set(task.success_seeds) & set(task.fitting_seeds)


def test_an_every_episode_test_stops_at_the_first_episode_below_the_bar():
    net = zero_network(2, 2)
    settings = CartPoleNoVel.Settings(episodes=1, success_episodes=6, success_bar=9.0)
    probe = CartPoleNoVel(settings, seed=2)
    episodes = [probe.episode(net, s) for s in probe.success_seeds]
    short = [k for k, (r, _) in enumerate(episodes) if r < 9.0]
    assert short and short[0] < 5, ("seed 2 must give a short episode before the last", episodes)
    assert probe.evaluate(net) >= 9.0  # the gate: the fitting episode is at the bar

    import dataclasses

    strict = CartPoleNoVel(dataclasses.replace(settings, success_every_episode=True), seed=2)
    strict.evaluate(net)
    played = sum(n for _, n in episodes[: short[0] + 1])
    assert strict.success_test(net) == (False, played)
    # The average test plays them all; with the bar one step lower both pass.
    assert probe.success_test(net) == (False, sum(n for _, n in episodes))
    lower = CartPoleNoVel(dataclasses.replace(settings, success_bar=8.0,
                                              success_every_episode=True), seed=2)
    lower.evaluate(net)
    assert min(r for r, _ in episodes) >= 8.0
    assert lower.success_test(net) == (True, sum(n for _, n in episodes))


def test_a_task_without_a_test_asks_for_none():
    assert CartPoleNoVel(seed=1).success_test is None
