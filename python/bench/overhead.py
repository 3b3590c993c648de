"""What one network call costs from Python, beside the environment step it serves.

    python python/bench/overhead.py [--calls N]

Times, in one run: one call of a 10-8-1 tanh network in eant (`network(obs)`), in
neat-python (`FeedForwardNetwork.activate`) and in PyTorch (`torch.nn.Sequential` under
`torch.no_grad()`), each with the same weights, and one `step` of Gymnasium's Pendulum-v1.
A package that is not installed is reported as such. Prints microseconds per call (the
best of five repetitions) and eant's call as a fraction of Pendulum's step.
"""

import argparse
import json
import timeit

import numpy as np

import eant

INPUTS, HIDDEN, OUTPUTS = 10, 8, 1


def weights():
    rng = np.random.default_rng(0)
    return rng.normal(0, 0.5, (HIDDEN, INPUTS)), rng.normal(0, 0.5, (OUTPUTS, HIDDEN))


def eant_network(w1, w2):
    # One tanh output over eight tanh hidden neurons, each reading every input.
    genes = [{"neuron": {"id": 0, "inputs": HIDDEN, "activation": "tanh"}, "weight": 0.0}]
    for h in range(HIDDEN):
        genes.append({"neuron": {"id": 1 + h, "inputs": INPUTS, "activation": "tanh"},
                      "weight": float(w2[0, h])})
        genes += [{"input": k, "weight": float(w1[h, k])} for k in range(INPUTS)]
    return eant.from_json(json.dumps({"format": "eant-genome/1", "inputs": INPUTS,
                                      "outputs": OUTPUTS, "genes": genes}))


def neat_network(w1, w2):
    import neat

    # neat-python's tanh is tanh(2.5 z): a response of 0.4 makes it tanh(z).
    tanh, response = neat.activations.tanh_activation, 0.4
    inputs = [-(k + 1) for k in range(INPUTS)]
    hidden = [10 + h for h in range(HIDDEN)]
    evals = [(hidden[h], tanh, sum, 0.0, response,
              [(inputs[k], w1[h, k]) for k in range(INPUTS)]) for h in range(HIDDEN)]
    evals.append((0, tanh, sum, 0.0, response, [(hidden[h], w2[0, h]) for h in range(HIDDEN)]))
    return neat.nn.FeedForwardNetwork(inputs, [0], evals)


def torch_network(w1, w2):
    import torch

    net = torch.nn.Sequential(torch.nn.Linear(INPUTS, HIDDEN, bias=False), torch.nn.Tanh(),
                              torch.nn.Linear(HIDDEN, OUTPUTS, bias=False), torch.nn.Tanh()).double()
    with torch.no_grad():
        net[0].weight.copy_(torch.tensor(w1))
        net[2].weight.copy_(torch.tensor(w2))
    return net


def best_microseconds(call, calls):
    return min(timeit.repeat(call, number=calls, repeat=5)) / calls * 1e6


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calls", type=int, default=20000)
    calls = parser.parse_args().calls
    w1, w2 = weights()
    obs = np.linspace(-1, 1, INPUTS)
    expected = np.tanh(w2 @ np.tanh(w1 @ obs))
    figures = {}

    net = eant_network(w1, w2)
    np.testing.assert_allclose(net(obs), expected, rtol=1e-12)
    figures["eant network(obs)"] = best_microseconds(lambda: net(obs), calls)
    try:
        neat_net = neat_network(w1, w2)
        listed = obs.tolist()
        np.testing.assert_allclose(neat_net.activate(listed), expected, rtol=1e-9)
        figures["neat-python activate"] = best_microseconds(lambda: neat_net.activate(listed), calls)
    except ImportError:
        figures["neat-python activate"] = None
    try:
        import torch

        torch_net = torch_network(w1, w2)
        tensor = torch.tensor(obs)
        with torch.no_grad():
            np.testing.assert_allclose(torch_net(tensor).numpy(), expected, rtol=1e-12)

            def torch_call():
                torch_net(torch.from_numpy(obs))

            figures["torch Sequential (no_grad)"] = best_microseconds(torch_call, calls)
    except ImportError:
        figures["torch Sequential (no_grad)"] = None
    import gymnasium

    env = gymnasium.make("Pendulum-v1")
    env.reset(seed=0)
    action = np.array([0.5])

    def step():
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset()

    figures["Pendulum-v1 step"] = best_microseconds(step, calls)
    for name, value in figures.items():
        print(f"{name:30s} " + ("not installed" if value is None else f"{value:8.2f} µs"))
    ratio = figures["eant network(obs)"] / figures["Pendulum-v1 step"]
    print(f"eant's call is {ratio:.3f} of Pendulum-v1's step (target: at most 0.2)")


if __name__ == "__main__":
    main()
