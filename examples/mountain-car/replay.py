"""Replays an eant-cluster genome in Gymnasium's own MountainCarContinuous-v0.

    pip install gymnasium
    python3 examples/mountain-car/replay.py examples/mountain-car/champion.json

The network is evaluated as docs/genome.md, section 3, defines it (a right-to-left scan
of the linear genome with a stack), here in plain Python with the platform's tanh: a
replay needs the same policy, not the same last bits. Each observation (position,
velocity) becomes the inputs ((position + 0.3) / 0.9, velocity / 0.07); the network's
one output is the action. Prints the average return over the episodes, from Gymnasium's
own start states (the first reset seeded with --seed), and exits 1 below the bar of 90.
"""

import argparse
import json
import math
import sys

import gymnasium as gym
import numpy as np

ACTIVATIONS = {
    "linear": lambda x: x,
    "tanh": math.tanh,
    "sigmoid": lambda x: 1.0 / (1.0 + math.exp(-x)),
}


class Network:
    """A genome of the eant-genome/1 format, stepped as the reference interpreter does."""

    def __init__(self, genome):
        if genome.get("format") != "eant-genome/1":
            raise ValueError("not an eant-genome/1 file")
        self.inputs = genome["inputs"]
        self.genes = genome["genes"]
        # For a forward jumper whose source lies to its left: each neuron's subtree end.
        self.end = {}
        for start in range(len(self.genes)):
            if "neuron" in self.genes[start]:
                self.end[start] = self._subtree_end(start)
        self.index_of = {
            g["neuron"]["id"]: i for i, g in enumerate(self.genes) if "neuron" in g
        }
        self.previous = {}

    def _subtree_end(self, start):
        pending, i = 1, start
        while pending:
            gene = self.genes[i]
            pending += gene["neuron"]["inputs"] - 1 if "neuron" in gene else -1
            i += 1
        return i

    def reset(self):
        self.previous = {}

    def _activation(self, neuron_index, x, current):
        gene = self.genes[neuron_index]
        nid = gene["neuron"]["id"]
        if nid not in current:
            self._evaluate(neuron_index, self.end[neuron_index], x, current)
        return current[nid]

    def _evaluate(self, begin, end, x, current):
        stack = []
        for i in range(end - 1, begin - 1, -1):
            gene = self.genes[i]
            w = gene["weight"]
            if "input" in gene:
                stack.append(x[gene["input"]] * w)
            elif "bias" in gene:
                stack.append(w)
            elif "forward" in gene:
                source = self.index_of[gene["forward"]]
                stack.append(self._activation(source, x, current) * w)
            elif "recurrent" in gene:
                stack.append(self.previous.get(gene["recurrent"], 0.0) * w)
            else:
                neuron = gene["neuron"]
                total = 0.0
                for _ in range(neuron["inputs"]):
                    total += stack.pop()
                nid = neuron["id"]
                if nid not in current:
                    current[nid] = ACTIVATIONS[neuron["activation"]](total)
                stack.append(current[nid] * w)
        return stack

    def step(self, x):
        current = {}
        self._evaluate(0, len(self.genes), x, current)
        outputs = [
            current[g["neuron"]["id"]]
            for i, g in enumerate(self.genes)
            if "neuron" in g and self._is_output(i)
        ]
        self.previous = current
        return outputs

    def _is_output(self, index):
        # Output neurons are the top-level genes: walk the top level by subtree ends.
        i = 0
        while i < len(self.genes):
            if i == index:
                return True
            i = self.end[i]
        return False


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("genome")
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    with open(args.genome) as f:
        net = Network(json.load(f))
    env = gym.make("MountainCarContinuous-v0")
    returns = []
    for episode in range(args.episodes):
        obs, _ = env.reset(seed=args.seed if episode == 0 else None)
        net.reset()
        total, done = 0.0, False
        while not done:
            position, velocity = float(obs[0]), float(obs[1])
            (y,) = net.step([(position + 0.3) / 0.9, velocity / 0.07])
            obs, reward, terminated, truncated, _ = env.step(
                np.array([y], dtype=np.float32)
            )
            total += float(reward)
            done = terminated or truncated
        returns.append(total)
    average = sum(returns) / len(returns)
    print(
        json.dumps(
            {
                "gymnasium": gym.__version__,
                "episodes": len(returns),
                "seed": args.seed,
                "average_return": average,
                "min_return": min(returns),
                "solved": average >= 90.0,
            }
        )
    )
    sys.exit(0 if average >= 90.0 else 1)


if __name__ == "__main__":
    main()
