"""The MARLAS world as a PettingZoo ``ParallelEnv``."""

from __future__ import annotations

import json
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from . import _core


class MarlasParallelEnv(ParallelEnv):
    """N robots sampling a field, one agent per robot (``robot_0`` ... ``robot_{N-1}``).

    The world, sensing, communication, teammate-belief filters, belief map and features are the
    Rust code of ``marlas sim``; each agent chooses its robot's move, and the robot's brain then
    applies the deployment rules of the run to it as to its own policy's choice: the stall guard,
    collision avoidance and the wall safety (``infos[agent]["replaced"]`` says when one of them
    replaced the move, ``infos[agent]["executed"]`` the move the world applied).

    Keys: the run-spec keys (``field``, ``size``, ``agents``, ``horizon``, ``comm_radius``,
    ``history_len``, ``start``, ``seed``, ``fail``, ``failures``, ``rules`` ..., ``spec=`` a spec
    file). ``policy=`` a policy file: the run adopts the rules it records, as
    ``marlas sim --policy`` does (without it the run's rules are the keys', by default the
    ``marlas`` preset).

    - observation: ``observations="features"`` (default) the learned policy's 49 inputs:
      24 belief-map regions scaled to [0, 1], 24 regions of summed teammate beliefs in
      [0, N-1], the scale (the largest raw region mean, at most the field's maximum);
      ``observations="maps"`` a (3, H, W) array: the belief reward map, the summed teammate
      beliefs, the robot's own cell (one-hot).
    - action: ``Discrete(8)``, the moves N NE E SE S SW W NW (``marlas.ACTIONS``); a move off the
      grid stays, a move into a nodata cell is turned by the wall safety.
    - reward: the training reward of the robot's move (its share of the cell's value, the
      revisit penalty on a consumed cell, the collision penalty).
    - terminations: a robot stopped by the failure plan; truncations: the horizon H.
    - infos: ``tick``, ``cell``, ``action_mask`` (int8, the moves that do not reach a nodata
      cell), ``data``, ``executed``, ``replaced``, the team's ``discounted_reward`` and
      ``collected`` so far; at the horizon also ``summary`` (the numbers of summary.json).
      ``infos="mask"``: only ``action_mask`` (fixed keys, for wrappers that build tensors of
      the infos, e.g. TorchRL's ``PettingZooWrapper``).
    - ``reset(seed=s)`` runs seed s (starts, sensing noise, the robots' draws); the same seed and
      actions give the same episode. ``render()`` gives the run picture as an RGB array.
    """

    metadata = {"name": "marlas_v0", "render_modes": ["rgb_array"], "is_parallelizable": True}

    def __init__(
        self, render_mode: str | None = None, observations: str = "features", infos: str = "full", **keys: Any
    ):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise _core.MarlasError(f"render_mode={render_mode!r}: use 'rgb_array' or None")
        if infos not in ("full", "mask"):
            raise _core.MarlasError(f"infos={infos!r}: use 'full' or 'mask' (only action_mask)")
        self._full_infos = infos == "full"
        self.render_mode = render_mode
        self.observations = observations
        self._core = _core.Env(keys, observations)
        n = self._core.agents
        self.possible_agents = [f"robot_{i}" for i in range(n)]
        self._ids = {a: i for i, a in enumerate(self.possible_agents)}
        self.agents: list[str] = []
        self._last_obs: dict[str, np.ndarray] = {}
        self.horizon = self._core.horizon
        shape, low, high = self._core.observation_bounds()
        self._shape = tuple(shape)
        low = np.frombuffer(low, dtype="<f4").reshape(self._shape).astype(np.float32)
        high = np.frombuffer(high, dtype="<f4").reshape(self._shape).astype(np.float32)
        self._observation_spaces = {
            a: spaces.Box(low=low, high=high, shape=self._shape, dtype=np.float32) for a in self.possible_agents
        }
        self._action_spaces = {a: spaces.Discrete(8) for a in self.possible_agents}
        sshape, shigh = self._core.state_bounds()
        shigh = np.frombuffer(shigh, dtype="<f4").reshape(tuple(sshape)).astype(np.float32)
        self.state_space = spaces.Box(low=np.zeros_like(shigh), high=shigh, dtype=np.float32)
        self._summary: dict[str, Any] | None = None

    def observation_space(self, agent: str) -> spaces.Box:
        return self._observation_spaces[agent]

    def action_space(self, agent: str) -> spaces.Discrete:
        return self._action_spaces[agent]

    @property
    def rules(self) -> dict[str, Any]:
        """The rules the episodes run under (record them with a policy trained here)."""
        return json.loads(self._core.rules_json())

    @property
    def seed(self) -> int:
        """The seed of the current episode."""
        return self._core.seed

    def spec_toml(self) -> str:
        """The resolved run spec (the keys over the defaults) as TOML."""
        return self._core.spec_toml()

    def reset(self, seed: int | None = None, options: dict | None = None):
        live = self._core.reset(None if seed is None else int(seed))
        self.agents = [self.possible_agents[i] for i in live]
        self._summary = None
        self._last_obs = self._observe(live)
        return dict(self._last_obs), self._infos(live, {})

    def step(self, actions: dict[str, Any]):
        if self._summary is None and not self._last_obs and not self.agents:
            raise _core.MarlasError("step() before reset()")
        if not self.agents:
            return {}, {}, {}, {}, {}
        n = len(self.possible_agents)
        moves: list[int | None] = [None] * n
        for agent, a in actions.items():
            i = self._index(agent)
            if agent not in self.agents:
                raise _core.MarlasError(f"step(): {agent} has stopped and takes no action")
            moves[i] = _action(agent, a)
        before = [self._ids[a] for a in self.agents]
        rewards, data, stopped, done = self._core.step(moves)
        stopped = set(stopped)
        live = [i for i in before if i not in stopped]
        names = [self.possible_agents[i] for i in before]
        rew = {a: float(rewards[i]) for a, i in zip(names, before)}
        term = {a: i in stopped for a, i in zip(names, before)}
        trunc = {a: bool(done) and i not in stopped for a, i in zip(names, before)}
        extra = {i: data[i] for i in before}
        if done:
            self._summary = json.loads(self._core.summary_json())
        obs = self._observe(live)
        infos = self._infos(live, extra)
        for i in before:
            a = self.possible_agents[i]
            if a not in obs:
                # A robot stopped by the plan: its last observation, and what its move collected.
                obs[a] = self._last_obs[a]
                infos[a] = (
                    {"tick": self._core.progress()[0], "data": extra[i], "stopped": True}
                    if self._full_infos
                    else {"action_mask": np.zeros(8, dtype=np.int8)}
                )
            if done and self._full_infos:
                infos[a]["summary"] = self._summary
        self.agents = [] if done else [self.possible_agents[i] for i in live]
        self._last_obs = obs
        return dict(obs), rew, term, trunc, infos

    def render(self):
        if self.render_mode is None:
            gymnasium.logger.warn("render() without render_mode: make the environment with render_mode='rgb_array'")
            return None
        h, w, rgb = self._core.render()
        return np.frombuffer(rgb, dtype=np.uint8).reshape(h, w, 3).copy()

    def state(self) -> np.ndarray:
        """The global state (for centralised critics): the unconsumed true field and the robots per
        cell, shape (2, H, W)."""
        return np.frombuffer(self._core.state(), dtype="<f4").reshape(self.state_space.shape).copy()

    def summary(self) -> dict[str, Any]:
        """The episode's metrics so far (complete at the horizon): summary.json's numbers."""
        return json.loads(self._core.summary_json())

    def trajectories(self) -> list[list[tuple[int, int]]]:
        """Every robot's cells from its start, (row, col)."""
        return self._core.trajectories()

    def close(self):
        pass

    def _index(self, agent: str) -> int:
        try:
            return self._ids[agent]
        except KeyError:
            raise _core.MarlasError(f"step(): unknown agent {agent!r} (the agents are robot_0 ... robot_{len(self.possible_agents) - 1})") from None

    def _observe(self, live: list[int]) -> dict[str, np.ndarray]:
        flat = np.frombuffer(self._core.observe(), dtype="<f4").reshape((len(live),) + self._shape).copy()
        return {self.possible_agents[i]: flat[k] for k, i in enumerate(live)}

    def _infos(self, live: list[int], data: dict[int, float]) -> dict[str, dict[str, Any]]:
        out = {}
        if not self._full_infos:
            for i, (_, _, mask, _, _) in zip(live, self._core.details()):
                out[self.possible_agents[i]] = {"action_mask": np.frombuffer(mask, dtype=np.int8).copy()}
            return out
        tick, discounted, collected = self._core.progress()
        for i, (row, col, mask, executed, replaced) in zip(live, self._core.details()):
            out[self.possible_agents[i]] = {
                "tick": tick,
                "cell": (row, col),
                "action_mask": np.frombuffer(mask, dtype=np.int8).copy(),
                "data": data.get(i, 0.0),
                "executed": executed,
                "replaced": replaced,
                "discounted_reward": discounted,
                "collected": collected,
            }
        return out


def _action(agent: str, a: Any) -> int:
    try:
        v = int(a)
    except (TypeError, ValueError):
        raise _core.MarlasError(f"step(): {agent}: action {a!r} is not an integer 0..7 (Discrete(8))") from None
    if v != a and not (isinstance(a, np.ndarray) and a.shape == ()):
        raise _core.MarlasError(f"step(): {agent}: action {a!r} is not an integer 0..7 (Discrete(8))")
    return v
