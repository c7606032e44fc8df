import os
import subprocess
import sys

import numpy as np
import pytest

from ndso.robot import DHTable, SerialChain, pa10_chain, transform_from_xyz_rpy


def random_chain(rng: np.random.Generator, n: int = 5, name: str = "rand") -> SerialChain:
    """A chain with random a, alpha, d, offsets and a random base placement."""
    rows = np.column_stack(
        [
            rng.uniform(-0.3, 0.3, n),
            rng.uniform(-np.pi, np.pi, n),
            rng.uniform(-0.3, 0.3, n),
            rng.uniform(-np.pi, np.pi, n),
        ]
    )
    base = transform_from_xyz_rpy(rng.uniform(-1, 1, 3), rng.uniform(-np.pi, np.pi, 3))
    return SerialChain(DHTable.from_rows(rows), base, name)


@pytest.fixture
def cold_cache_run(tmp_path):
    """Run a Python script in a fresh process with an empty Numba cache; return its stdout (fails on a non-zero exit).

    Kernels cached, or compiled earlier in the same process, hide a kernel that cannot compile on its own path:
    a fresh process compiles everything from the script's first call.
    """

    def run(script: str) -> str:
        env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "numba-cache")}
        out = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, timeout=1500)
        assert out.returncode == 0, out.stderr[-1500:]
        return out.stdout

    return run


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20181114)


@pytest.fixture(params=["pa10", "random5", "random9"])
def chain(request, rng) -> SerialChain:
    if request.param == "pa10":
        return pa10_chain("pa10", transform_from_xyz_rpy([0.3, -0.2, 0.315], [0.1, 0.2, 0.3]))
    return random_chain(rng, int(request.param.removeprefix("random")))
