"""Replays a GymTask champion in Gymnasium itself, with nothing of eant: numpy, Gymnasium
and the champion's JSON.

    python examples/python/replay.py CHAMPION.json ENV_ID [--episodes 100] [--mask 1,3]

The network is evaluated as docs/genome.md, section 3, defines the linear genome, here in
numpy with the platform's tanh: a replay needs the same policy, not the same last bits.
The observation and action follow GymTask's rules (docs/python.md, section 3): finite
observation bounds mapped onto [-1, 1], outputs mapped from [-1, 1] onto the action box
and clipped (or their argmax for a discrete action); `--raw` passes the observation as it
is (a task with `scale_observations = False`). `--mask 1,3` wraps the environment in
the RL Zoo's masking, which multiplies those observation components by 0 (its
MaskVelocityWrapper, written out below); a network with fewer inputs than the
observation has components (a GymTask with `masked`) reads the others. The episodes are
the held-out ones, reset seeds 2^31 + k. Prints the average return as JSON; `--bar R`
exits 1 below R.
"""

import argparse
import json
import math
import sys

import gymnasium as gym
import numpy as np

HELDOUT_SEED_BASE = 2**31
ACTIVATIONS = {
    "linear": lambda v: v,
    "tanh": math.tanh,
    "sigmoid": lambda v: 1.0 / (1.0 + math.exp(-v)),
}


class GenomeNetwork:
    """An eant-genome/1 network: each neuron sums its children in genome order."""

    def __init__(self, genome):
        if genome.get("format") != "eant-genome/1":
            raise ValueError("not an eant-genome/1 file")
        self.genes = genome["genes"]
        self.inputs = genome["inputs"]
        count = len(self.genes)
        # Where each gene's subtree ends, from the right: a leaf is one gene long.
        self.ends = [0] * (count + 1)
        for i in range(count - 1, -1, -1):
            gene, j = self.genes[i], i + 1
            if "neuron" in gene:
                for _ in range(gene["neuron"]["inputs"]):
                    j = self.ends[j]
            self.ends[i] = j
        self.at = {g["neuron"]["id"]: i for i, g in enumerate(self.genes) if "neuron" in g}
        self.outputs, i = [], 0
        while i < count:  # the top level: one subtree per output neuron
            self.outputs.append(i)
            i = self.ends[i]
        self.previous = {}

    def reset(self):
        self.previous = {}

    def __call__(self, x):
        current = {}

        def activation(i):
            neuron = self.genes[i]["neuron"]
            if neuron["id"] not in current:
                total, j = 0.0, i + 1
                for _ in range(neuron["inputs"]):
                    total += contribution(j)
                    j = self.ends[j]
                current[neuron["id"]] = ACTIVATIONS[neuron["activation"]](total)
            return current[neuron["id"]]

        def contribution(j):
            gene = self.genes[j]
            if "input" in gene:
                return float(x[gene["input"]]) * gene["weight"]
            if "bias" in gene:
                return gene["bias"]
            if "forward" in gene:
                return activation(self.at[gene["forward"]]) * gene["weight"]
            if "recurrent" in gene:
                return self.previous.get(gene["recurrent"], 0.0) * gene["weight"]
            return activation(j) * gene["weight"]

        outputs = np.array([activation(i) for i in self.outputs])
        for i in self.at.values():  # every neuron's activation, for the next step
            activation(i)
        self.previous = current
        return outputs


class MaskVelocity(gym.ObservationWrapper):
    """The RL Baselines3 Zoo's MaskVelocityWrapper: the observation times a 0/1 mask."""

    def __init__(self, env, indices):
        super().__init__(env)
        self.mask = np.ones_like(env.observation_space.sample())
        self.mask[indices] = 0.0

    def observation(self, observation):
        return observation * self.mask


def affine_of(space):
    low = np.asarray(space.low, dtype=np.float64)
    high = np.asarray(space.high, dtype=np.float64)
    finite = np.isfinite(low) & np.isfinite(high) & (high > low)
    low, high = np.where(finite, low, -1.0), np.where(finite, high, 1.0)
    return np.where(finite, (high + low) / 2, 0.0), np.where(finite, 2.0 / (high - low), 1.0)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("genome")
    parser.add_argument("env_id")
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--mask", default="", help="observation indices set to 0, e.g. 1,3")
    parser.add_argument("--raw", action="store_true", help="observations as they are, unscaled")
    parser.add_argument("--bar", type=float, default=None)
    args = parser.parse_args()
    with open(args.genome) as f:
        net = GenomeNetwork(json.load(f))
    masked = [int(k) for k in args.mask.split(",") if k]
    env = gym.make(args.env_id)
    centre, scale = affine_of(env.observation_space)
    if masked:
        env = MaskVelocity(env, masked)
    if args.raw:
        centre, scale = np.zeros_like(centre), np.ones_like(scale)
    # The components the network reads: all, or those the mask leaves.
    kept = np.arange(len(centre))
    if net.inputs != len(centre):
        kept = np.array([i for i in kept if i not in masked])
        if net.inputs != len(kept):
            sys.exit(f"the network reads {net.inputs} inputs; the observation has "
                     f"{len(centre)} components, {len(kept)} of them unmasked")
    discrete = isinstance(env.action_space, gym.spaces.Discrete)
    returns = []
    for k in range(args.episodes):
        obs, _ = env.reset(seed=HELDOUT_SEED_BASE + k)
        net.reset()
        total, done = 0.0, False
        while not done:
            obs = np.asarray(obs, dtype=np.float64)
            out = net(((obs - centre) * scale)[kept])
            if discrete:
                action = int(np.argmax(out))
            else:
                low = np.asarray(env.action_space.low, dtype=np.float64)
                high = np.asarray(env.action_space.high, dtype=np.float64)
                action = np.clip(low + (out + 1.0) * 0.5 * (high - low), low, high)
            obs, reward, terminated, truncated, _ = env.step(action)
            total += float(reward)
            done = terminated or truncated
        returns.append(total)
    average = float(np.mean(returns))
    print(json.dumps({"env": args.env_id, "gymnasium": gym.__version__,
                      "episodes": len(returns), "average_return": average,
                      "min_return": float(np.min(returns))}))
    if args.bar is not None and average < args.bar:
        sys.exit(1)


if __name__ == "__main__":
    main()
