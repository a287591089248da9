"""REINFORCE on the MARLAS world in numpy alone: every robot samples from one shared policy
(centralised training, decentralised execution, as `marlas train` does), the network is the
MARLAS shape (49 -> 128 -> 128 -> 8, tanh), and the trained network is saved as a policy file and
run by `marlas sim --policy`.

    python python/examples/reinforce.py --iterations 40 --out out/py-policy.bin

A few minutes on two cores with the defaults. It prints the team's discounted reward per
iteration (the evaluation metric, from the episodes' summaries) and, at the end, the summary of
`marlas sim --policy` with the saved file next to the random walk's.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import marlas


def init(rng: np.random.Generator, sizes=(49, 128, 128, 8)):
    """Glorot-uniform weights, zero biases (the initialisation `marlas train` uses)."""
    ws, bs = [], []
    for a, b in zip(sizes[:-1], sizes[1:]):
        limit = np.sqrt(6.0 / (a + b))
        ws.append(rng.uniform(-limit, limit, size=(a, b)))
        bs.append(np.zeros(b))
    return ws, bs


def forward(ws, bs, x):
    """Logits and the hidden activations (for the backward pass)."""
    hs = [x]
    for k, (w, b) in enumerate(zip(ws, bs)):
        z = hs[-1] @ w + b
        hs.append(np.tanh(z) if k < len(ws) - 1 else z)
    return hs[-1], hs


def masked_softmax(logits, mask):
    z = np.where(mask, logits, -np.inf)
    z = z - z.max(axis=-1, keepdims=True)
    e = np.exp(z)
    return e / e.sum(axis=-1, keepdims=True)


def backward(ws, hs, dlogits):
    """Gradients of sum(dlogits * logits) with respect to every weight and bias."""
    gw, gb = [None] * len(ws), [None] * len(ws)
    d = dlogits
    for k in range(len(ws) - 1, -1, -1):
        gw[k] = hs[k].T @ d
        gb[k] = d.sum(axis=0)
        if k > 0:
            d = (d @ ws[k].T) * (1.0 - hs[k] ** 2)
    return gw, gb


class Adam:
    def __init__(self, params, lr):
        self.lr, self.t = lr, 0
        self.m = [np.zeros_like(p) for p in params]
        self.v = [np.zeros_like(p) for p in params]

    def step(self, params, grads, b1=0.9, b2=0.999, eps=1e-8):
        self.t += 1
        for p, g, m, v in zip(params, grads, self.m, self.v):
            m *= b1
            m += (1 - b1) * g
            v *= b2
            v += (1 - b2) * g * g
            mh, vh = m / (1 - b1**self.t), v / (1 - b2**self.t)
            p += self.lr * mh / (np.sqrt(vh) + eps)  # ascent on the return


def episode(env, ws, bs, seed, rng):
    """One episode with every robot sampling; per robot its inputs, masks, actions and rewards."""
    obs, infos = env.reset(seed=seed)
    steps = {a: ([], [], [], []) for a in env.possible_agents}
    final = None
    while env.agents:
        agents = list(env.agents)
        x = np.stack([obs[a] for a in agents]).astype(np.float64)
        mask = np.stack([infos[a]["action_mask"] for a in agents]).astype(bool)
        mask[~mask.any(axis=1)] = True
        p = masked_softmax(forward(ws, bs, x)[0], mask)
        u = rng.random(len(agents))
        acts = np.minimum((p.cumsum(axis=1) < u[:, None]).sum(axis=1), 7)
        obs, rew, term, trunc, infos = env.step({a: int(k) for a, k in zip(agents, acts)})
        for j, a in enumerate(agents):
            xs, ms, as_, rs = steps[a]
            xs.append(x[j])
            ms.append(mask[j])
            as_.append(acts[j])
            rs.append(rew[a])
            if "summary" in infos[a]:
                final = infos[a]["summary"]
    return steps, final


def returns(rewards, gamma):
    g, out = 0.0, np.zeros(len(rewards))
    for t in range(len(rewards) - 1, -1, -1):
        g = rewards[t] + gamma * g
        out[t] = g
    return out


def train(args):
    rng = np.random.default_rng(args.seed)
    # Training rollouts run without the stall guard (a deployment rule), as `marlas train` does;
    # the saved file records the deployment rules.
    env = marlas.parallel_env(agents=args.agents, rules={"stall_guard": 0})
    deployed_rules = marlas.parallel_env(agents=args.agents).rules
    ws, bs = init(rng)
    opt = Adam(ws + bs, args.lr)
    started = time.time()
    curve = []
    for it in range(args.iterations):
        batch_x, batch_m, batch_a, batch_g, scores = [], [], [], [], []
        for e in range(args.episodes):
            steps, summary = episode(env, ws, bs, seed=args.seed * 100_000 + it * args.episodes + e, rng=rng)
            gamma = summary["config"]["gamma"]
            scores.append(summary["discounted_reward"])
            for xs, ms, as_, rs in steps.values():
                if xs:
                    batch_x += xs
                    batch_m += ms
                    batch_a += as_
                    batch_g.append(returns(np.array(rs), gamma))
        g = np.concatenate(batch_g)
        adv = (g - g.mean()) / (g.std() + 1e-8)
        x, m, a = np.array(batch_x), np.array(batch_m), np.array(batch_a)
        logits, hs = forward(ws, bs, x)
        p = masked_softmax(logits, m)
        dlogits = -p
        dlogits[np.arange(len(a)), a] += 1.0
        gw, gbs = backward(ws, hs, dlogits * adv[:, None] / len(a))
        opt.step(ws + bs, gw + gbs)
        curve.append(float(np.mean(scores)))
        print(f"iteration {it + 1:3d}  team discounted reward {curve[-1]:8.3f}  ({time.time() - started:5.1f} s)", flush=True)
    policy = marlas.Policy(
        weights=[w.astype(np.float32) for w in ws], biases=[b.astype(np.float32) for b in bs], rules=deployed_rules
    )
    return policy, curve


def marlas_bin(given: str | None) -> str | None:
    if given:
        return given
    repo = Path(__file__).resolve().parents[2]
    target = Path(os.environ.get("CARGO_TARGET_DIR", repo / "target"))
    for p in [target / "release" / "marlas", target / "debug" / "marlas"]:
        if p.is_file():
            return str(p)
    return shutil.which("marlas")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--iterations", type=int, default=40)
    ap.add_argument("--episodes", type=int, default=8, help="episodes per iteration")
    ap.add_argument("--agents", type=int, default=5)
    ap.add_argument("--lr", type=float, default=3e-3)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--out", default="out/py-policy.bin", help="the policy file to write")
    ap.add_argument("--marlas", help="the marlas binary (default: the workspace's build, else PATH)")
    args = ap.parse_args()
    policy, curve = train(args)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    marlas.save_policy(out, policy)
    print(f"wrote {out} (first iteration {curve[0]:.3f}, last {curve[-1]:.3f})")
    exe = marlas_bin(args.marlas)
    if exe is None:
        print("no marlas binary found: run it yourself with  marlas sim --policy", out)
        return 0
    with tempfile.TemporaryDirectory() as d:
        for name, extra in [("trained", ["--policy", str(out)]), ("random", ["--controller", "random"])]:
            run = subprocess.run(
                [exe, "sim", "--agents", str(args.agents), *extra, "--out", f"{d}/{name}"],
                capture_output=True,
                text=True,
            )
            if run.returncode != 0:
                print(run.stderr, file=sys.stderr)
                return 1
            s = json.loads(Path(f"{d}/{name}/summary.json").read_text())
            print(f"marlas sim {' '.join(extra)}: discounted reward {s['discounted_reward']:.3f}, overlap {s['overlap_percentage']:.1f}%")
    return 0


if __name__ == "__main__":
    sys.exit(main())
