r"""The NDSO scheme: from the state of all arms to the standard QP (56)–(58).

.. math::

    \min_x \; ½ xᵀ W x + dᵀ x \quad \text{s.t.} \quad C x = h, \; ζ⁻ ≤ x ≤ ζ⁺

with x = θ̈ [rad/s²] of every arm stacked, W = I by default, d = b(t) (30),
C = blockdiag(J_k), h = r̈_af (48)/(49), and ζ± folded from the angle, velocity and
acceleration limits (§3.1). Table 2's four sets are four :class:`SchemeSettings`.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace

import numpy as np

from .._validate import finite_array, non_negative, positive
from ..exceptions import ConfigError, ShapeError
from ..limits import JointLimits
from ..task import Task
from .terms import Reference, SchemeParams, qp_terms, qp_terms_buffers, structure

__all__ = ["SchemeSettings", "QP", "build_qp", "scheme_params", "TABLE2_SETS", "VARPI"]

#: ϖ, the stand-in for an infinite bound (the paper's 1e10): on the multipliers η, and on θ̈ without limits.
VARPI = 1e10

#: λ_v [1/s]: the velocity-derived bound λ_v(θ̇± − θ̇) stays outside ±6 rad/s² while
#: |θ̇| ≤ 1.2 rad/s (80 % of the ±1.5 rad/s limit), and a joint approaches its velocity limit
#: exponentially (time constant 50 ms) instead of overshooting.
LAMBDA_V_DEFAULT = 20.0
#: λ_p [1/s²]: the angle-derived bound λ_p(θ± ∓ ϑ − θ) leaves the ±6 rad/s² box untouched
#: farther than 6/λ_p = 0.015 rad from the critical area, and saturates at full braking
#: within 0.015 rad past it, so a joint arriving at up to ≈0.3 rad/s stops inside ϑ.
LAMBDA_P_DEFAULT = 400.0
#: a_b [rad/s²]: the braking bound lets every joint stop before its critical area with half the
#: ±6 rad/s² limit, keeping the other half for the task and for the lag of the first-order
#: approach (overshoot of the braking curve ≤ (a_b/λ_v)²/(2(6 − a_b)) ≈ 0.004 rad < ϑ).
BRAKING_DEFAULT = 3.0


@dataclass(frozen=True)
class SchemeSettings:
    """Switches and parameters of the NDSO scheme (defaults: the paper's full scheme, set 4).

    repetitive: use d = b(t) (drift-free criterion); off gives d = 0 (Table 2, set 1).
    limits: fold the physical limits into ζ±; off gives ζ± = ±ϖ (set 2).
    feedback: use ρ_p, ρ_v in r̈_af; off is ρ_p = ρ_v = 0 (set 3).
    alpha, beta [1/s]: the neural-dynamic gains of (30). rho_p [1/s²], rho_v [1/s]: feedback.
    lambda_v [1/s], lambda_p [1/s²], vartheta [rad]: the limit conversion of §3.1.
    braking_deceleration [rad/s²]: ndso's extension of §3.1, a braking bound that keeps a fast
    joint from overshooting its angle limit (see ``scheme.terms.qp_terms``); 0 gives the
    paper's conversion exactly.
    varpi: the stand-in for infinity (ϖ). weight: diagonal of W (None means W = I).
    """

    repetitive: bool = True
    limits: bool = True
    feedback: bool = True
    alpha: float = 4.0
    beta: float = 4.0
    rho_p: float = 1.0
    rho_v: float = 200.0
    lambda_v: float = LAMBDA_V_DEFAULT
    lambda_p: float = LAMBDA_P_DEFAULT
    vartheta: float = 0.01
    braking_deceleration: float = BRAKING_DEFAULT
    varpi: float = VARPI
    weight: tuple[float, ...] | None = field(default=None)

    def __post_init__(self) -> None:
        for name in ("alpha", "beta", "lambda_v", "lambda_p", "varpi"):
            object.__setattr__(self, name, positive(name, getattr(self, name)))
        for name in ("rho_p", "rho_v", "vartheta", "braking_deceleration"):
            object.__setattr__(self, name, non_negative(name, getattr(self, name)))
        for name in ("repetitive", "limits", "feedback"):
            if not isinstance(getattr(self, name), bool):
                raise ConfigError(f"{name} must be true or false, got {getattr(self, name)!r}")
        if self.weight is not None:
            w = finite_array("weight", self.weight)
            if w.ndim != 1 or np.any(w <= 0):
                raise ConfigError(f"weight must be a vector of positive numbers, got {self.weight!r}")
            object.__setattr__(self, "weight", tuple(float(v) for v in w))

    def replace(self, **changes: object) -> SchemeSettings:
        """A copy with some fields changed (validated again)."""
        unknown = sorted(set(changes) - set(asdict(self)))
        if unknown:
            raise ConfigError(f"unknown scheme settings {unknown}; valid: {', '.join(asdict(self))}")
        return replace(self, **changes)  # type: ignore[arg-type]  # names checked above, values by __post_init__

    def to_dict(self) -> dict:
        """The fields as a JSON-ready dict."""
        return asdict(self)

    def weight_matrix(self, n: int) -> np.ndarray:
        """W (n, n)."""
        if self.weight is None:
            return np.eye(n)
        if len(self.weight) != n:
            raise ShapeError(f"weight has {len(self.weight)} entries, the system has {n} joints")
        return np.diag(self.weight)

    @property
    def effective_rho(self) -> tuple[float, float]:
        """(ρ_p, ρ_v) as used: zero when feedback is off."""
        return (self.rho_p, self.rho_v) if self.feedback else (0.0, 0.0)


#: Table 2 of the paper as settings: set k ↦ SchemeSettings.
TABLE2_SETS: dict[int, SchemeSettings] = {
    1: SchemeSettings(repetitive=False),
    2: SchemeSettings(limits=False),
    3: SchemeSettings(feedback=False),
    4: SchemeSettings(),
}


@dataclass(frozen=True)
class QP:
    """The standard QP (56)–(58), with optional general inequalities (ndso's extension).

    min ½xᵀWx + dᵀx  s.t.  Cx = h,  Ax ≤ b,  lower ≤ x ≤ upper.

    ``crossed`` counts joints whose converted bounds crossed and were collapsed to a point.
    ``blocks`` (optional): the first variable of each block of C and the total, when C is
    block-diagonal (the scheme's QP always is: one block per arm, or per pair of arms in a
    relative task); solvers may exploit it. ``task_blocks``: the first row of each block and the
    total (None: 3 rows per block, a position task).
    ``A`` (P, N), ``b`` (P,): the inequality rows (default: none, P = 0, the paper's QP);
    ``labels``: one name per inequality row, used when a row cannot be met (default
    ``"inequality k"``). Multipliers: η (M,) of Cx = h and μ (P,) ≥ 0 of Ax ≤ b, with
    stationarity Wx + d − Cᵀη + Aᵀμ + (box terms) = 0 (docs/equations.md, "General
    inequalities").
    """

    W: np.ndarray
    d: np.ndarray
    C: np.ndarray
    h: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    crossed: int = 0
    blocks: tuple[int, ...] | None = None
    task_blocks: tuple[int, ...] | None = None
    A: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    b: np.ndarray = field(default_factory=lambda: np.zeros(0))
    labels: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if self.blocks is not None:
            b = tuple(int(v) for v in self.blocks)
            rb = 3 * np.arange(len(b)) if self.task_blocks is None else self.task_blocks
            r = tuple(int(v) for v in rb)
            if (
                b[0] != 0
                or b[-1] != self.d.shape[0]
                or len(r) != len(b)
                or r[0] != 0
                or r[-1] != self.h.shape[0]
                or any(x >= y for x, y in zip(b, b[1:], strict=False))
                or any(x >= y for x, y in zip(r, r[1:], strict=False))
            ):
                raise ShapeError(
                    f"QP blocks {b} (variables) and {r} (rows) must split the {self.d.shape[0]} variables and "
                    f"{self.h.shape[0]} rows into one block per arm"
                )
            object.__setattr__(self, "blocks", b)
            object.__setattr__(self, "task_blocks", r)
        self._check_inequalities()

    def _check_inequalities(self) -> None:
        n = self.d.shape[0]
        if np.shape(self.A) == (0, 0) and np.shape(self.b) == (0,) and not self.labels:  # no rows: the paper's QP
            object.__setattr__(self, "A", np.zeros((0, n)))
            return
        A = np.asarray(self.A, dtype=float)
        if A.size == 0 and A.ndim == 2 and A.shape[1] == 0:
            A = np.zeros((0, n))
        b = np.asarray(self.b, dtype=float)
        if A.ndim != 2 or A.shape[1] != n:
            raise ShapeError(f"inequality matrix A must have shape (P, {n}), got {A.shape}")
        p = A.shape[0]
        if b.shape != (p,):
            raise ShapeError(f"inequality bound b must have shape ({p},) for A of shape {A.shape}, got {b.shape}")
        if not (np.all(np.isfinite(A)) and np.all(np.isfinite(b))):
            raise ShapeError("inequality rows A, b must be finite")
        labels = tuple(str(v) for v in self.labels) or tuple(f"inequality {k}" for k in range(p))
        if len(labels) != p:
            raise ShapeError(f"{len(labels)} inequality labels for {p} rows")
        object.__setattr__(self, "A", np.ascontiguousarray(A))
        object.__setattr__(self, "b", b)
        object.__setattr__(self, "labels", labels)

    @property
    def n_vars(self) -> int:
        """N, the number of variables (joint accelerations)."""
        return int(self.d.shape[0])

    @property
    def n_eq(self) -> int:
        """M, the number of task equalities."""
        return int(self.h.shape[0])

    @property
    def n_ineq(self) -> int:
        """P, the number of inequality rows Ax ≤ b (0: the paper's QP)."""
        return int(self.b.shape[0])

    def objective(self, x: np.ndarray) -> float:
        """½ xᵀWx + dᵀx."""
        return float(0.5 * x @ self.W @ x + self.d @ x)

    def lvi(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(M, q, u⁻, u⁺)`` of the LVI (59): M = [[W, −Cᵀ], [C, 0]], q = [d; −h].

        With inequalities, u = [x; η; μ], M = [[W, −Cᵀ, Aᵀ], [C, 0, 0], [−A, 0, 0]] and
        q = [d; −h; b]. u⁻, u⁺ are the bounds of x only; η lies in [−ϖ, ϖ] and μ in [0, ϖ].
        """
        m, p = self.n_eq, self.n_ineq
        if p == 0:
            M = np.block([[self.W, -self.C.T], [self.C, np.zeros((m, m))]])
            return M, np.concatenate([self.d, -self.h]), self.lower, self.upper
        zmm, zmp, zpp = np.zeros((m, m)), np.zeros((m, p)), np.zeros((p, p))
        M = np.block([[self.W, -self.C.T, self.A.T], [self.C, zmm, zmp], [-self.A, zmp.T, zpp]])
        return M, np.concatenate([self.d, -self.h, self.b]), self.lower, self.upper

    def inequality_violation(self, x: np.ndarray) -> np.ndarray:
        """max(Ax − b, 0) (P,): by how much x misses each inequality row."""
        return np.maximum(self.A @ x - self.b, 0.0)

    def kkt_residual(self, x: np.ndarray, eta: np.ndarray, mu: np.ndarray | None = None) -> float:
        """max of ‖Cx − h‖∞, box violation, the natural stationarity residual ‖x − P(x − g)‖∞ and,
        with inequalities, the natural residual ‖min(μ, b − Ax)‖∞ of Ax ≤ b.

        g = Wx + d − Cᵀη + Aᵀμ is the Lagrangian gradient; the natural residuals are zero exactly
        when the box multipliers exist with the right signs and μ ≥ 0, Ax ≤ b, μᵀ(b − Ax) = 0
        (complementarity). ``mu`` may be omitted when the QP has no inequalities (NaN otherwise).
        """
        g = self.W @ x + self.d - self.C.T @ eta
        ineq = 0.0
        if self.n_ineq:
            if mu is None:
                return float("nan")
            g = g + self.A.T @ mu
            ineq = float(np.max(np.abs(np.minimum(mu, self.b - self.A @ x))))
        stat = np.max(np.abs(x - np.clip(x - g, self.lower, self.upper)), initial=0.0)
        return float(max(stat, self.primal_residual(x), ineq))

    def primal_residual(self, x: np.ndarray) -> float:
        """max(‖Cx − h‖∞, box violation, max(Ax − b, 0)) at x: zero exactly when x is feasible."""
        eq = np.max(np.abs(self.C @ x - self.h), initial=0.0)
        box = max(np.max(self.lower - x, initial=0.0), np.max(x - self.upper, initial=0.0), 0.0)
        return float(max(eq, box, np.max(self.inequality_violation(x), initial=0.0)))

    def task_residual(self, x: np.ndarray) -> float:
        """‖Cx − h‖₂ [m/s²]: how far x is from the task equality."""
        return float(np.linalg.norm(self.C @ x - self.h))


def scheme_params(settings: SchemeSettings, limits: JointLimits, q_ref: np.ndarray) -> SchemeParams:
    """The scheme's constants as the compiled kernels take them (:class:`ndso.scheme.terms.SchemeParams`).

    ``limits``: the stacked limits of all arms; ``q_ref`` (N,): θ(0) [rad] of the repetitive
    criterion.
    """
    rho_p, rho_v = settings.effective_rho
    s = settings
    return SchemeParams(float(s.alpha), float(s.beta), float(rho_p), float(rho_v), s.repetitive, s.limits,
                        float(s.lambda_v), float(s.lambda_p), float(s.vartheta), float(s.braking_deceleration),
                        float(s.varpi), np.ascontiguousarray(q_ref, dtype=float), limits.angle_lower,
                        limits.angle_upper, limits.velocity_lower, limits.velocity_upper, limits.acceleration_lower,
                        limits.acceleration_upper)  # fmt: skip


def build_qp(task: Task, settings: SchemeSettings, t: float, q: object, dq: object, q_ref: object | None = None) -> QP:
    """The QP of the scheme at time t [s] and stacked state (q [rad], dq [rad/s]).

    ``q_ref`` is θ(0) of the repetitive criterion (the task's q0 by default).
    """
    sys = task.system
    n = sys.n_joints
    qv = finite_array("q", q, (n,))
    dqv = finite_array("dq", dq, (n,))
    qr = task.q0 if q_ref is None else finite_array("q_ref", q_ref, (n,))
    tt = np.array([float(t)])
    f, J, Jd = sys.kinematics(qv, dqv, task.sample_orientations(tt)[0])
    ref = Reference(*(a[0] for a in task.sample_paths(tt)))
    terms = qp_terms_buffers(n, sys.n_task)
    W = settings.weight_matrix(n)
    scheme = scheme_params(settings, task.stacked_limits, qr)
    crossed = qp_terms(qv, dqv, f, J, Jd, ref, scheme, structure(W, J, sys.starts, sys.rows), terms)
    return QP(W, terms.d, J, terms.h, terms.lower, terms.upper, int(crossed), *sys.blocks)
