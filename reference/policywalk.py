#!/usr/bin/env python3
"""PolicyWalk (Ramachandran & Amir, IJCAI 2007) in plain numpy: an independent implementation
of the sampler of the `irl` crate, written from the algorithm's description in
docs/modelling.md section 5, not from the Rust code. It reads the files `pipeline birl` reads
(irl/README.md, "`pipeline birl` file formats") and writes JSON.

It shares no code and no random stream with the Rust sampler: a chain here visits other
rewards than a chain there. What the two must share is the target distribution (tested by
irl/tests/irl/reference.rs against the posterior enumerated over a whole grid) and the
likelihood of every reward (the same test evaluates it here at the Rust sampler's MAP).

    python3 reference/policywalk.py MDP.json DEMOS.json [--steps N] [--seed S] [--visits]
    python3 reference/policywalk.py MDP.json DEMOS.json --likelihood-at REWARD.json

Conventions (docs/modelling.md section 5): Q(x, a) = r(x) + gamma * sum_y P_a(x, y) V(y); the
likelihood of a pair is softmax(eta * Q(x, .))[a]; the prior is uniform on the grid
{k * delta : |k * delta| <= rmax}^|S|; each step proposes one of the 2|S| grid neighbours
uniformly, a proposal out of the box is rejected, the policy is re-solved by policy iteration
only when it stops being optimal, and Metropolis-Hastings accepts on the likelihood.
"""

import argparse
import json
import sys
import time

import numpy as np

SETTINGS = {"gamma": 0.9, "eta": 5.0, "rmax": 1.0, "delta": 0.1, "steps": 3000, "burn_in": 0,
            "seed": 0}
OPTIMAL_TOL = 1e-9  # a policy stays optimal while no action beats it by more than this


def read_problem(mdp_path, demos_path):
    with open(mdp_path) as f:
        spec = json.load(f)
    p = np.array(spec.get("p", spec.get("P")), dtype=float)  # [action][state][next]
    settings = {k: spec.get(k, v) for k, v in SETTINGS.items()}
    with open(demos_path) as f:
        demos = [(int(x), int(a)) for x, a in json.load(f)]
    return p, settings, demos


def policy_values(p, gamma, policy, r):
    n = p.shape[1]
    p_pi = p[policy, np.arange(n), :]
    return np.linalg.solve(np.eye(n) - gamma * p_pi, r)


def q_values(p, gamma, r, v):
    return r[:, None] + gamma * np.einsum("axy,y->xa", p, v)


def policy_iteration(p, gamma, r, policy):
    """Optimal Q by policy iteration from `policy`; returns (policy, Q)."""
    policy = policy.copy()
    for _ in range(10_000):
        q = q_values(p, gamma, r, policy_values(p, gamma, policy, r))
        current = q[np.arange(len(r)), policy]
        better = q.max(axis=1) > current + OPTIMAL_TOL
        if not better.any():
            return policy, q
        policy = np.where(better, q.argmax(axis=1), policy)
    raise RuntimeError("policy iteration did not converge")


def log_likelihood(q, demos, eta):
    z = eta * q
    top = z.max(axis=1, keepdims=True)
    log_soft = z - top - np.log(np.exp(z - top).sum(axis=1, keepdims=True))
    return float(sum(log_soft[x, a] for x, a in demos))


class Grid:
    def __init__(self, rmax, delta):
        self.k_max = int(np.floor(rmax / delta + 1e-9))
        self.rmax = rmax

    def value(self, k):
        return k * self.rmax / self.k_max


def walk(p, settings, demos, steps, seed, visits):
    """The chain; the mean and the visits count the rewards after each proposal past burn-in."""
    gamma, eta, burn_in = settings["gamma"], settings["eta"], settings["burn_in"]
    grid = Grid(settings["rmax"], settings["delta"])
    n = p.shape[1]
    rng = np.random.default_rng(seed)
    k = rng.integers(-grid.k_max, grid.k_max + 1, size=n)
    r = grid.value(k)
    policy, q = policy_iteration(p, gamma, r, np.zeros(n, dtype=int))
    ll = log_likelihood(q, demos, eta)
    best = (ll, k.copy(), q)
    side = 2 * grid.k_max + 1
    counts = np.zeros(side**n, dtype=np.int64) if visits else None
    place = side ** np.arange(n)
    total = np.zeros(n)
    accepted = 0
    for proposal in range(steps):
        j = rng.integers(0, 2 * n)
        i, step = j // 2, (1 if j % 2 == 0 else -1)
        if abs(k[i] + step) <= grid.k_max:
            k_new = k.copy()
            k_new[i] += step
            r_new = grid.value(k_new)
            policy_new, q_new = policy_iteration(p, gamma, r_new, policy)
            ll_new = log_likelihood(q_new, demos, eta)
            if ll_new >= ll or rng.random() < np.exp(ll_new - ll):
                k, r, policy, q, ll = k_new, r_new, policy_new, q_new, ll_new
                accepted += 1
                if ll > best[0] + 1e-9 * abs(best[0]):
                    best = (ll, k.copy(), q)
        if proposal < burn_in:
            continue
        total += r
        if visits:
            counts[int(((k + grid.k_max) * place).sum())] += 1
    ll_map, k_map, q_map = best
    out = {
        "map_reward": [float(v) for v in grid.value(k_map)],
        "policy": [int(a) for a in q_map.argmax(axis=1)],
        "log_likelihood": ll_map,
        "posterior_mean": [float(v) for v in total / max(steps - burn_in, 1)],
        "acceptance_rate": accepted / max(steps, 1),
        "steps": steps,
        "burn_in": burn_in,
        "seed": seed,
    }
    if visits:
        out["grid_values"] = [float(grid.value(k)) for k in range(-grid.k_max, grid.k_max + 1)]
        out["visits"] = [int(c) for c in counts]
    return out


def likelihood_at(p, settings, demos, reward_path):
    with open(reward_path) as f:
        r = np.array(json.load(f), dtype=float)
    n = p.shape[1]
    policy, q = policy_iteration(p, settings["gamma"], r, np.zeros(n, dtype=int))
    return {
        "log_likelihood": log_likelihood(q, demos, settings["eta"]),
        "policy": [int(a) for a in q.argmax(axis=1)],
        "q": [[float(v) for v in row] for row in q],
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("mdp")
    ap.add_argument("demos")
    ap.add_argument("--steps", type=int, help="proposals (default: the MDP file's, else 3000)")
    ap.add_argument("--seed", type=int, help="numpy seed (default: the MDP file's, else 0)")
    ap.add_argument("--visits", action="store_true",
                    help="count visits per grid point, in the order index = sum_x k_x * side^x")
    ap.add_argument("--likelihood-at", metavar="REWARD.json",
                    help="evaluate the log-likelihood of the demonstration at this reward")
    ap.add_argument("--time", action="store_true", help="print steps per second on stderr")
    args = ap.parse_args()
    p, settings, demos = read_problem(args.mdp, args.demos)
    if args.likelihood_at:
        out = likelihood_at(p, settings, demos, args.likelihood_at)
    else:
        steps = args.steps if args.steps is not None else settings["steps"]
        seed = args.seed if args.seed is not None else settings["seed"]
        start = time.perf_counter()
        out = walk(p, settings, demos, steps, seed, args.visits)
        if args.time:
            rate = steps / (time.perf_counter() - start)
            print(f"{rate:.0f} steps/s", file=sys.stderr)
    json.dump(out, sys.stdout)
    sys.stdout.write("\n")


if __name__ == "__main__":
    main()
