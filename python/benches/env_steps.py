"""Environment steps per second of `marlas.parallel_env` with random actions (one env step moves
every robot once), on the training setting by default: N = 5, 30x30 mixture of Gaussians,
H = 200, features observations.

    python python/benches/env_steps.py [--agents 5] [--size 30x30] [--episodes 20] [--observations features]

Prints env steps/s and robot steps/s (env steps x N, the unit of `marlas train`'s rollout figure
in docs/PERFORMANCE.md), the median of three timed repetitions after a warm-up episode.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

import marlas


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--agents", type=int, default=5)
    ap.add_argument("--size", default="30x30")
    ap.add_argument("--episodes", type=int, default=20, help="episodes per repetition")
    ap.add_argument("--observations", default="features", choices=["features", "maps"])
    args = ap.parse_args()
    env = marlas.parallel_env(agents=args.agents, size=args.size, observations=args.observations)
    rng = np.random.default_rng(0)

    def run(episodes: int) -> tuple[int, float]:
        steps, t0 = 0, time.perf_counter()
        for e in range(episodes):
            env.reset(seed=e)
            while env.agents:
                env.step({a: int(k) for a, k in zip(env.agents, rng.integers(0, 8, len(env.agents)))})
                steps += 1
        return steps, time.perf_counter() - t0

    run(1)
    rates = []
    for _ in range(3):
        steps, secs = run(args.episodes)
        rates.append(steps / secs)
    rate = statistics.median(rates)
    print(
        f"marlas.parallel_env N={args.agents} {args.size} {args.observations}, random actions: "
        f"{rate:,.0f} env steps/s ({rate * args.agents:,.0f} robot steps/s; "
        f"repetitions {', '.join(f'{r:,.0f}' for r in rates)}; {args.episodes} episodes each)"
    )


if __name__ == "__main__":
    main()
