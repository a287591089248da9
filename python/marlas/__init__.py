"""The MARLAS multi-robot adaptive-sampling world for Python.

The same Rust world and robot brains as ``marlas sim`` (sensing, teammate beliefs, belief map,
features, collision avoidance, failures), as

- :func:`parallel_env`: a PettingZoo ``ParallelEnv`` whose agents choose the robots' moves;
- :func:`sim`: one episode of a controller, returning the numbers of ``summary.json``;
- :func:`load_policy` / :func:`save_policy`: the policy file format as numpy arrays, so a
  network trained in Python runs in ``marlas sim --policy`` and on the robot processes.

Every function takes the run-spec keys (docs/RUNTIME.md, "Run specs") as keyword arguments:
``field``, ``size``, ``agents``, ``horizon``, ``comm_radius``, ``history_len``, ``start``,
``seed``, ``fail``, ``failures``, ``rules`` ... and ``spec=`` a spec file they override.
Refused keys, values and files raise :class:`MarlasError` (a ``ValueError``) naming them.
"""

from __future__ import annotations

import json
import os
from typing import Any

from . import _core
from ._core import MarlasError
from .policy import Policy, load_policy, save_policy, shipped_policy

__all__ = [
    "MarlasError",
    "MarlasParallelEnv",
    "Policy",
    "aec_env",
    "load_policy",
    "parallel_env",
    "save_policy",
    "shipped_policy",
    "sim",
    "ACTIONS",
]

#: The eight moves, in the order of the action index (paper: the 8-connected neighbours).
ACTIONS = ("N", "NE", "E", "SE", "S", "SW", "W", "NW")


def sim(out: str | os.PathLike[str] | None = None, **keys: Any) -> dict[str, Any]:
    """One episode as ``marlas sim`` runs it; returns its summary (the numbers of summary.json).

    ``controller`` (default ``"marlas"``) and ``policy`` are keys like the others. With ``out``
    the output folder of ``marlas sim --out OUT`` is written as well.
    """
    return json.loads(_core.sim(keys, None if out is None else os.fspath(out)))


def parallel_env(**keys: Any) -> "MarlasParallelEnv":
    """The MARLAS world as a PettingZoo ``ParallelEnv`` (see :class:`MarlasParallelEnv`)."""
    from .env import MarlasParallelEnv

    return MarlasParallelEnv(**keys)


def aec_env(**keys: Any):
    """:func:`parallel_env` as a PettingZoo AEC environment (``parallel_to_aec``)."""
    from pettingzoo.utils.conversions import parallel_to_aec

    return parallel_to_aec(parallel_env(**keys))


def __getattr__(name: str):
    if name == "MarlasParallelEnv":
        from .env import MarlasParallelEnv

        return MarlasParallelEnv
    raise AttributeError(f"module 'marlas' has no attribute {name!r}")
