"""The result of a run: time series, the settings that produced it, and its metrics."""

from __future__ import annotations

import csv
import json
import os
import tempfile
import zipfile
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
        try:
            os.replace(tmp, path)
        except OSError as exc:  # name the file that could not be written, not the temporary one
            raise OSError(exc.errno, exc.strerror, os.fspath(path)) from exc
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


class SimulationResult:
    """Recorded series of a run (arrays with one row per recorded instant), its config and metrics.

    Series (N joints, M task rows): ``t`` (k,) [s]; ``q``, ``dq``, ``ddq`` (k, N) in
    [rad], [rad/s], [rad/s²]; ``rd``, ``r`` (k, M) the task rows, desired and actual: on position
    rows the end-effector position in the world frame [m], on orientation rows 0 and
    log(R R_dᵀ) [rad] (so r_d − r is the orientation error e_R); ``lower``, ``upper`` (k, N) the
    box ζ± [rad/s²]; ``residual`` (k,)
    ‖Cθ̈ − h‖ [m/s²]; ``solver_error`` (k,) the network's ‖e‖∞ or the exact solver's KKT
    residual; ``iterations`` (k,) the solver's iterations at that step (for the networks: micro-steps
    since the previous sample); ``crossed`` (k,) joints whose converted bounds crossed; ``infeasible`` (k,).
    ``task_axes``: per arm the task axes of its rows (see :class:`ndso.robot.MultiArm`; None:
    x, y, z for every arm). The attributes ``rd``, ``r`` are the positions only, (k, 3K) [m]
    (NaN on a position axis an arm does not track); ``series["rd"]`` holds every task row.
    """

    def __init__(
        self,
        series: dict[str, np.ndarray],
        arm_names: Sequence[str],
        starts: Sequence[int],
        limits: Sequence[JointLimits],
        config: dict,
        wall_time_s: float = float("nan"),
        task_axes: Sequence[Sequence[int]] | None = None,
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
        K = len(self.arm_names)
        self.task_axes = tuple(tuple(int(a) for a in ax) for ax in task_axes) if task_axes else ((0, 1, 2),) * K
        if len(self.task_axes) != K:
            raise ConfigError(f"task_axes has {len(self.task_axes)} entries for {K} arms")
        self.task_starts = [0, *np.cumsum([len(a) for a in self.task_axes]).tolist()]
        if self.series["rd"].shape[1:] != (self.task_starts[-1],):
            raise ConfigError(
                f"series rd has shape {self.series['rd'].shape}, the task has {self.task_starts[-1]} rows"
            )
        self._metrics: Metrics | None = None

    def _axis_view(self, key: str, k: int, axes: Sequence[int]) -> np.ndarray:
        """Columns of series ``key`` for arm k's task axes ``axes`` (k, len(axes)); NaN where not tracked.

        An arm that tracks no position axis at all (it only holds its pose relative to another)
        gets its actual end-effector position p_B from θ as ``r``, and as ``rd`` the position its
        relative rows ask for, p_A + R_A c = p_B + (relative position error) (NaN on a relative
        axis it does not track), so that its position error is its relative position error.
        """
        s = self.series[key]
        out = np.full((s.shape[0], len(axes)), np.nan)
        for c, a in enumerate(axes):
            if a in self.task_axes[k]:
                out[:, c] = s[:, self.task_starts[k] + self.task_axes[k].index(a)]
        if tuple(axes) == (0, 1, 2) and not any(a < 3 for a in self.task_axes[k]):
            chain = self._chain(k)
            if chain is not None:
                sl = slice(self.starts[k], self.starts[k + 1])
                out = np.array([chain.position(q) for q in self.series["q"][:, sl]]).reshape(-1, 3)
                if key == "rd":
                    out = out + (self._axis_view("rd", k, (6, 7, 8)) - self._axis_view("r", k, (6, 7, 8)))
        return out

    def _chain(self, k: int):
        """Arm k rebuilt from the run's config (``system.arms``), or None when the config has none."""
        from .robot import SerialChain

        try:
            return SerialChain.from_dict(self.config["system"]["arms"][k])
        except (KeyError, IndexError, TypeError, ConfigError):
            return None

    def relative_error(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """(position [m], orientation [rad]) errors (k, 3) each of an arm's relative rows (NaN where untracked).

        Position: R_A c − (p_B − p_A), the hand's offset from where the partner's hand holds it;
        orientation: log(R_A R_c R_Bᵀ) (docs/equations.md, "Relative tasks").
        """
        k = self.arm_names.index(name)
        return (self._axis_view("rd", k, (6, 7, 8)) - self._axis_view("r", k, (6, 7, 8)),
                self._axis_view("rd", k, (9, 10, 11)) - self._axis_view("r", k, (9, 10, 11)))  # fmt: skip

    @property
    def rd(self) -> np.ndarray:
        """Desired end-effector positions (k, 3K) [m] (NaN on an untracked axis)."""
        return np.hstack([self._axis_view("rd", k, (0, 1, 2)) for k in range(len(self.arm_names))])

    @property
    def r(self) -> np.ndarray:
        """Actual end-effector positions (k, 3K) [m] (NaN on an untracked axis)."""
        return np.hstack([self._axis_view("r", k, (0, 1, 2)) for k in range(len(self.arm_names))])

    @property
    def has_orientation(self) -> bool:
        """True when some arm tracks an orientation axis."""
        return any(a >= 3 for ax in self.task_axes for a in ax)

    def orientation_error(self, name: str) -> np.ndarray:
        """e_R = log(R_d Rᵀ) (k, 3) [rad] of one arm (world frame; NaN on an untracked axis)."""
        k = self.arm_names.index(name)
        return self._axis_view("rd", k, (3, 4, 5)) - self._axis_view("r", k, (3, 4, 5))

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
                self.rd,
                self.r,
                s["infeasible"],
                s["lower"],
                s["upper"],
                box=self.config.get("solver", {}).get("name") not in BOXLESS_SOLVERS,
                orientation_error={
                    a: self.orientation_error(a)
                    for k, a in enumerate(self.arm_names)
                    if any(3 <= x < 6 for x in self.task_axes[k])
                },
                relative_error={
                    a: self.relative_error(a)
                    for k, a in enumerate(self.arm_names)
                    if any(x >= 6 for x in self.task_axes[k])
                },
                collision=self.config.get("collision"),
            )
        return self._metrics

    def arm_slice(self, name: str) -> slice:
        """The columns of the stacked joint series that belong to arm ``name``."""
        if name not in self.arm_names:
            raise ConfigError(f"unknown arm {name!r}; arms: {', '.join(self.arm_names)}")
        k = self.arm_names.index(name)
        return slice(self.starts[k], self.starts[k + 1])

    def position_error(self, name: str) -> np.ndarray:
        """ε = r_d − f(θ) (k, 3) [m] of one arm (NaN on an untracked axis)."""
        k = self.arm_names.index(name)
        return self._axis_view("rd", k, (0, 1, 2)) - self._axis_view("r", k, (0, 1, 2))

    # --- persistence -------------------------------------------------------------------
    def save(self, path: str | os.PathLike) -> None:
        """Save to a compressed NPZ file (written atomically)."""
        meta = {
            "arm_names": self.arm_names,
            "starts": self.starts,
            "config": self.config,
            "limits": [{"name": lim.name, **lim.to_dict()} for lim in self.limits],
            "wall_time_s": self.wall_time_s,
            "task_axes": self.task_axes,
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
        except (OSError, KeyError, ValueError, EOFError, zipfile.BadZipFile) as exc:  # missing, cut short, not ndso's
            # NumPy reads a file that is no archive as a pickle and suggests allow_pickle: never for a result
            not_npz = isinstance(exc, (EOFError, zipfile.BadZipFile)) or "pickle" in str(exc)
            why = "not an .npz archive (cut short, or another kind of file)" if not_npz else str(exc)
            raise ConfigError(f"cannot read result file {os.fspath(path)!r}: {why}") from exc
        limits = [
            JointLimits.from_dict({k: v for k, v in d.items() if k != "name"}, name=d["name"]) for d in meta["limits"]
        ]
        return cls(series, meta["arm_names"], meta["starts"], limits, meta["config"], meta["wall_time_s"],
                   meta.get("task_axes"))  # fmt: skip

    def csv_columns(self) -> list[str]:
        """The header of :meth:`to_csv`: t, then per arm its q, dq, ddq, r_d and r columns.

        r_d and r have one column per task axis of the arm: ``rd_x`` … ``rd_z``, ``r_x`` … ``r_z``
        [m] for position axes; for orientation axes ``e_rx``, ``e_ry``, ``e_rz``: the components
        of the orientation error e_R = log(R_d Rᵀ) [rad] (after the position columns); for the
        relative axes of a relative task ``e_rel_x`` … ``e_rel_z`` [m] and ``e_rel_rx`` …
        ``e_rel_rz`` [rad], the errors of :meth:`relative_error`.
        """
        from .robot.multi_arm import TASK_AXIS_NAMES

        cols = ["t"]
        for k, name in enumerate(self.arm_names):
            nk = self.starts[k + 1] - self.starts[k]
            for pre in ("q", "dq", "ddq"):
                cols += [f"{name}.{pre}{i + 1}" for i in range(nk)]
            pos = [TASK_AXIS_NAMES[a] for a in self.task_axes[k] if a < 3]
            cols += [f"{name}.rd_{a}" for a in pos] + [f"{name}.r_{a}" for a in pos]
            cols += [f"{name}.e_{TASK_AXIS_NAMES[a]}" for a in self.task_axes[k] if a >= 3]  # e_rx…, e_rel_x…
        return cols

    def csv_matrix(self) -> np.ndarray:
        """The rows of :meth:`to_csv`, one per recorded instant, columns as :meth:`csv_columns`."""
        s = self.series
        blocks = [s["t"][:, None]]
        for k in range(len(self.arm_names)):
            sl = slice(self.starts[k], self.starts[k + 1])
            axes = np.asarray(self.task_axes[k])
            rows = np.arange(self.task_starts[k], self.task_starts[k + 1])
            pos, rot = rows[axes < 3], rows[axes >= 3]
            blocks += [s["q"][:, sl], s["dq"][:, sl], s["ddq"][:, sl], s["rd"][:, pos], s["r"][:, pos],
                       s["rd"][:, rot] - s["r"][:, rot]]  # fmt: skip
        return np.hstack(blocks)

    def to_csv(self, path: str | os.PathLike) -> None:
        """Write t, then per arm A: A.q1.., A.dq1.., A.ddq1.., A.rd_xyz, A.r_xyz (full precision)."""

        def write(tmp: str) -> None:
            with open(tmp, "w", newline="") as fh:
                self.write_csv_rows(fh)

        atomic_write(path, write)

    def write_csv_rows(self, fh, start: int = 0, stop: int | None = None, header: bool | None = None) -> None:
        """Write :meth:`to_csv`'s rows ``start:stop`` to the text file ``fh`` (opened with ``newline=""``).

        The header comes first where ``header`` is true (None: where ``start`` is 0); the pieces
        of consecutive ranges, one after the other, are the whole file. Each value is the ``repr``
        of its float, its shortest exact decimal: the CSV reads back bit for bit. Lines end in
        CRLF, as the ``csv`` module writes them.
        """
        mat = self.csv_matrix()[start:stop]
        if start == 0 if header is None else header:
            csv.writer(fh).writerow(self.csv_columns())
        for first in range(0, len(mat), 4096):
            fh.write("".join(",".join(map(repr, row)) + "\r\n" for row in mat[first : first + 4096].tolist()))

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
