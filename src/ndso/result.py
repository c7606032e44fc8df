"""The result of a run: time series, the settings that produced it, and its metrics."""

from __future__ import annotations

import csv
import json
import os
import tempfile
from collections.abc import Sequence
from pathlib import Path as FsPath
from typing import Any

import numpy as np

from .exceptions import ConfigError
from .limits import JointLimits
from .metrics import BOXLESS_SOLVERS, Metrics, compute_metrics

__all__ = ["SimulationResult", "atomic_write"]

SERIES = (
    "t", "q", "dq", "ddq", "rd", "r", "lower", "upper", "residual", "solver_error", "iterations", "crossed",
    "infeasible",
)  # fmt: skip


def atomic_write(path: str | os.PathLike, write) -> None:
    """Call ``write(tmp_path)`` then rename onto ``path``: readers never see a partial file."""
    path = FsPath(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=path.suffix or ".tmp", dir=path.parent)
    os.close(fd)
    try:
        write(tmp)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600 files; give the usual permissions
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


class SimulationResult:
    """Recorded series of a run (arrays with one row per recorded instant), its config and metrics.

    Series (N joints, M = 3K task rows): ``t`` (k,) [s]; ``q``, ``dq``, ``ddq`` (k, N) in
    [rad], [rad/s], [rad/s²]; ``rd``, ``r`` (k, M) desired and actual end-effector positions
    in the world frame [m]; ``lower``, ``upper`` (k, N) the box ζ± [rad/s²]; ``residual`` (k,)
    ‖Cθ̈ − h‖ [m/s²]; ``solver_error`` (k,) the network's ‖e‖∞ or the exact solver's KKT
    residual; ``iterations`` (k,) the solver's iterations at that step (for the networks: micro-steps
    since the previous sample); ``crossed`` (k,) joints whose converted bounds crossed; ``infeasible`` (k,).
    """

    def __init__(
        self,
        series: dict[str, np.ndarray],
        arm_names: Sequence[str],
        starts: Sequence[int],
        limits: Sequence[JointLimits],
        config: dict,
        wall_time_s: float = float("nan"),
    ):
        missing = [s for s in SERIES if s not in series]
        if missing:
            raise ConfigError(f"result series missing: {missing}")
        self.series = {k: np.asarray(series[k]) for k in SERIES}
        self.arm_names = tuple(arm_names)
        self.starts = [int(s) for s in starts]
        self.limits = tuple(limits)
        self.config = config
        self.wall_time_s = float(wall_time_s)
        self._metrics: Metrics | None = None

    def __getattr__(self, name: str) -> np.ndarray:
        series = self.__dict__.get("series", {})
        if name in series:
            return series[name]
        raise AttributeError(name)

    @property
    def metrics(self) -> Metrics:
        """The run's metrics, typed (see :class:`ndso.metrics.Metrics`; ``.to_dict()`` for JSON)."""
        if self._metrics is None:
            s = self.series
            self._metrics = compute_metrics(
                self.arm_names,
                self.starts,
                self.limits,
                s["t"],
                s["q"],
                s["dq"],
                s["ddq"],
                s["rd"],
                s["r"],
                s["infeasible"],
                s["lower"],
                s["upper"],
                box=self.config.get("solver", {}).get("name") not in BOXLESS_SOLVERS,
            )
        return self._metrics

    def arm_slice(self, name: str) -> slice:
        """The columns of the stacked joint series that belong to arm ``name``."""
        if name not in self.arm_names:
            raise ConfigError(f"unknown arm {name!r}; arms: {', '.join(self.arm_names)}")
        k = self.arm_names.index(name)
        return slice(self.starts[k], self.starts[k + 1])

    def position_error(self, name: str) -> np.ndarray:
        """ε = r_d − f(θ) (k, 3) [m] of one arm."""
        k = self.arm_names.index(name)
        return self.series["rd"][:, 3 * k : 3 * k + 3] - self.series["r"][:, 3 * k : 3 * k + 3]

    # --- persistence -------------------------------------------------------------------
    def save(self, path: str | os.PathLike) -> None:
        """Save to a compressed NPZ file (written atomically)."""
        meta = {
            "arm_names": self.arm_names,
            "starts": self.starts,
            "config": self.config,
            "limits": [{"name": lim.name, **lim.to_dict()} for lim in self.limits],
            "wall_time_s": self.wall_time_s,
        }

        def write(tmp: str) -> None:
            with open(tmp, "wb") as fh:
                arrays: dict[str, Any] = {"meta": np.array(json.dumps(meta)), **self.series}
                np.savez_compressed(fh, **arrays)

        atomic_write(path, write)

    @classmethod
    def load(cls, path: str | os.PathLike) -> SimulationResult:
        """Load a result saved by :meth:`save`."""
        try:
            with np.load(path, allow_pickle=False) as z:
                meta = json.loads(str(z["meta"]))
                series = {k: z[k] for k in SERIES}
        except (OSError, KeyError, ValueError) as exc:
            raise ConfigError(f"cannot read result file {os.fspath(path)!r}: {exc}") from exc
        limits = [
            JointLimits.from_dict({k: v for k, v in d.items() if k != "name"}, name=d["name"]) for d in meta["limits"]
        ]
        return cls(series, meta["arm_names"], meta["starts"], limits, meta["config"], meta["wall_time_s"])

    def csv_columns(self) -> list[str]:
        """The header of :meth:`to_csv`: t, then per arm its q, dq, ddq, r_d and r columns."""
        cols = ["t"]
        for k, name in enumerate(self.arm_names):
            nk = self.starts[k + 1] - self.starts[k]
            for pre in ("q", "dq", "ddq"):
                cols += [f"{name}.{pre}{i + 1}" for i in range(nk)]
            cols += [f"{name}.rd_{a}" for a in "xyz"] + [f"{name}.r_{a}" for a in "xyz"]
        return cols

    def csv_matrix(self) -> np.ndarray:
        """The rows of :meth:`to_csv`, one per recorded instant, columns as :meth:`csv_columns`."""
        s = self.series
        blocks = [s["t"][:, None]]
        for k in range(len(self.arm_names)):
            sl = slice(self.starts[k], self.starts[k + 1])
            blocks += [
                s["q"][:, sl],
                s["dq"][:, sl],
                s["ddq"][:, sl],
                s["rd"][:, 3 * k : 3 * k + 3],
                s["r"][:, 3 * k : 3 * k + 3],
            ]
        return np.hstack(blocks)

    def to_csv(self, path: str | os.PathLike) -> None:
        """Write t, then per arm A: A.q1.., A.dq1.., A.ddq1.., A.rd_xyz, A.r_xyz (full precision)."""
        cols, mat = self.csv_columns(), self.csv_matrix()

        def write(tmp: str) -> None:
            # repr of a Python float is its shortest exact decimal: the CSV reads back bit for bit
            with open(tmp, "w", newline="") as fh:
                csv.writer(fh).writerow(cols)
                for start in range(0, len(mat), 4096):
                    fh.write("".join(",".join(map(repr, row)) + "\r\n" for row in mat[start : start + 4096].tolist()))

        atomic_write(path, write)

    def joint_trajectories(self, joint_names: dict[str, Sequence[str]] | None = None) -> dict:
        """The run as robot software reads it: one ``trajectory_msgs/JointTrajectory``-shaped dict per arm.

        Per arm: ``joint_names`` (from ``joint_names[arm]``, else ``<arm>_joint<i>``) and
        ``points``, each with ``positions`` [rad], ``velocities`` [rad/s], ``accelerations``
        [rad/s²] and ``time_from_start`` {sec, nanosec} (prismatic joints in m, m/s, m/s²).
        """
        arms = []
        t = self.series["t"]
        sec = np.floor(t).astype(np.int64)
        nsec = np.rint((t - sec) * 1e9).astype(np.int64)
        carry = nsec >= 1_000_000_000
        sec, nsec = sec + carry, np.where(carry, nsec - 1_000_000_000, nsec)
        for name in self.arm_names:
            s = self.arm_slice(name)
            q, dq, ddq = self.series["q"][:, s], self.series["dq"][:, s], self.series["ddq"][:, s]
            names = list(joint_names[name]) if joint_names and name in joint_names else [
                f"{name}_joint{i + 1}" for i in range(q.shape[1])]  # fmt: skip
            if len(names) != q.shape[1]:
                raise ConfigError(f"arm {name!r} has {q.shape[1]} joints, {len(names)} joint names were given")
            points = [
                {"positions": q[i].tolist(), "velocities": dq[i].tolist(), "accelerations": ddq[i].tolist(),
                 "time_from_start": {"sec": int(sec[i]), "nanosec": int(nsec[i])}}
                for i in range(len(t))
            ]  # fmt: skip
            arms.append({"arm": name, "joint_names": names, "points": points})
        return {"format": "trajectory_msgs/JointTrajectory", "arms": arms}

    def to_joint_trajectory(self, path: str | os.PathLike, joint_names: dict[str, Sequence[str]] | None = None) -> None:
        """Write :meth:`joint_trajectories` as JSON (``.json``) or YAML (``.yaml``/``.yml``), atomically."""
        data = self.joint_trajectories(joint_names)
        yaml_out = os.fspath(path).endswith((".yaml", ".yml"))

        def write(tmp: str) -> None:
            with open(tmp, "w", encoding="utf-8") as fh:
                if yaml_out:
                    import yaml

                    yaml.safe_dump(data, fh, sort_keys=False)
                else:
                    json.dump(data, fh)

        atomic_write(path, write)
