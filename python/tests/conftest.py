"""Where the tests find the repository, the shared fields and the `marlas` binary."""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


def shared_data(name: str) -> Path:
    """A file of the shared data folder (`../shared/data` of the repository or of a parent)."""
    for base in [REPO, *REPO.parents]:
        d = base / ".." / "shared" / "data"
        if (d / "README.md").is_file():
            return (d / name).resolve()
    raise FileNotFoundError(f"no ../shared/data beside {REPO} or its parents")


def marlas_bin() -> Path:
    """`MARLAS_BIN`, else the workspace's debug or release build, else `marlas` on PATH."""
    if os.environ.get("MARLAS_BIN"):
        return Path(os.environ["MARLAS_BIN"])
    target = Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
    for profile in ["debug", "release"]:
        if (target / profile / "marlas").is_file():
            return target / profile / "marlas"
    found = shutil.which("marlas")
    if found:
        return Path(found)
    pytest.fail("no marlas binary: set MARLAS_BIN or run `cargo build -p marlas-launch` first")


@pytest.fixture
def run_marlas(tmp_path):
    """Runs `marlas ARGS...`; returns the completed process (fails the test on a non-zero exit)."""

    def run(*args: str) -> subprocess.CompletedProcess:
        p = subprocess.run([str(marlas_bin()), *args], capture_output=True, text=True, timeout=600)
        assert p.returncode == 0, f"marlas {' '.join(args)} failed:\n{p.stderr}"
        return p

    return run
