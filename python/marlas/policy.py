"""Policy files as numpy arrays: the MARLAS network (49 -> 128 -> 128 -> 8, tanh hidden layers,
softmax output) with the input layout and the rules its file records."""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from . import _core


@dataclass(eq=False)
class Policy:
    """A policy network and what its file records.

    ``weights[k]`` is layer k's (inputs, outputs) float32 matrix, ``biases[k]`` its outputs;
    ``rules`` the rules it was trained under (a dict of the ``[rules]`` keys, or None for a file
    that records none); ``layout`` and ``inputs`` name its input vector (the environment's
    observation with ``observations="features"``).
    """

    weights: list[np.ndarray]
    biases: list[np.ndarray]
    rules: dict[str, Any] | None = None
    layout: str = "basic"
    inputs: int = 49
    _network: Any = field(default=None, init=False, repr=False, compare=False)
    _key: Any = field(default=None, init=False, repr=False, compare=False)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Policy):
            return NotImplemented
        same = lambda a, b: len(a) == len(b) and all(np.array_equal(x, y) for x, y in zip(a, b))  # noqa: E731
        return (
            (self.rules, self.layout, self.inputs) == (other.rules, other.layout, other.inputs)
            and same(self.weights, other.weights)
            and same(self.biases, other.biases)
        )

    def header_json(self) -> str:
        return json.dumps({"layout": self.layout, "inputs": int(self.inputs), "rules": self.rules})

    def layers(self) -> list[tuple[int, int, bytes, bytes]]:
        out = []
        for k, (w, b) in enumerate(zip(self.weights, self.biases)):
            w = np.asarray(w)
            b = np.asarray(b)
            if w.ndim != 2 or b.ndim != 1:
                raise _core.MarlasError(f"policy: layer {k}: weights must be 2-D and biases 1-D")
            w32 = np.ascontiguousarray(w, dtype="<f4")
            b32 = np.ascontiguousarray(b, dtype="<f4")
            out.append((int(w.shape[0]), int(w.shape[1]), w32.tobytes(), b32.tobytes()))
        if len(self.weights) != len(self.biases):
            raise _core.MarlasError(f"policy: {len(self.weights)} weight matrices but {len(self.biases)} bias vectors")
        return out

    def network(self) -> "_core.Network":
        """The network as the robots run it (rebuilt when the arrays changed)."""
        key = (self.header_json(), tuple(np.asarray(a, dtype="<f4").tobytes() for a in [*self.weights, *self.biases]))
        if self._network is None or key != self._key:
            self._network = _core.Network(self.header_json(), self.layers())
            self._key = key
        return self._network

    def probabilities(self, x: np.ndarray) -> np.ndarray:
        """Action probabilities of one input (shape (49,)) or a batch (shape (B, 49)), computed by
        the robots' own code (bit for bit what they would compute)."""
        x = np.ascontiguousarray(x, dtype="<f4")
        p = np.frombuffer(self.network().probabilities(x.tobytes()), dtype="<f4")
        return p.reshape(x.shape[:-1] + (8,)).copy()

    def act(self, x: np.ndarray, action_mask: np.ndarray | None = None) -> np.ndarray | int:
        """The deployed move (``rules.act = "argmax"``): the most probable move the mask allows
        (the environment's ``infos[agent]["action_mask"]``), for one input or a batch."""
        x = np.ascontiguousarray(x, dtype="<f4")
        rows = x.reshape(-1, x.shape[-1])
        mask = np.ones((rows.shape[0], 8), dtype=np.uint8) if action_mask is None else np.asarray(action_mask)
        mask = np.ascontiguousarray(mask.reshape(rows.shape[0], 8) != 0, dtype=np.uint8)
        moves = np.array(self.network().act(rows.tobytes(), mask.tobytes()), dtype=np.int64)
        return int(moves[0]) if x.ndim == 1 else moves.reshape(x.shape[:-1])


def load_policy(path: str | os.PathLike[str]) -> Policy:
    """The policy file at ``path`` (format 1 or 2), as numpy arrays."""
    header, layers = _core.load_policy(os.fspath(path))
    return _policy_of(header, layers)


def save_policy(path: str | os.PathLike[str], policy: Policy) -> None:
    """Writes ``policy`` as a policy file (format 2) that ``marlas sim --policy`` and the robot
    processes load. A file loaded with :func:`load_policy` is written back byte for byte."""
    _core.save_policy(os.fspath(path), policy.header_json(), policy.layers())


def shipped_policy() -> Policy:
    """The policy every ``marlas`` binary ships (agent/policies/marlas.bin)."""
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        p = os.path.join(d, "marlas.bin")
        with open(p, "wb") as f:
            f.write(_core.SHIPPED_POLICY)
        return load_policy(p)


def _policy_of(header: str, layers) -> Policy:
    h = json.loads(header)
    weights, biases = [], []
    for rows, cols, w, b in layers:
        weights.append(np.frombuffer(w, dtype="<f4").reshape(rows, cols).astype(np.float32))
        biases.append(np.frombuffer(b, dtype="<f4").astype(np.float32))
    return Policy(weights=weights, biases=biases, rules=h.get("rules"), layout=h["layout"], inputs=h["inputs"])
