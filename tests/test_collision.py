"""Collision geometry: distances, their gradients and J̇θ̇ terms against oracles and finite differences."""

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, example, given, settings
from hypothesis import strategies as st
from scipy.optimize import minimize, minimize_scalar

from ndso.collision import (
    AvoidanceSettings,
    Box,
    CapsuleObstacle,
    CollisionModel,
    LinkCapsule,
    Plane,
    Sphere,
    avoidance_rows,
    with_rows,
)
from ndso.collision.broadphase import close_pairs, measure
from ndso.collision.distance import LINK_LINK, LINK_OBSTACLE, Geometry, LinkPoints, pair_terms, pair_terms_buffers
from ndso.collision.geometry import OBS_DATA_WIDTH
from ndso.exceptions import ConfigError
from ndso.robot import MultiArm, dual_arm, pa10_chain
from ndso.scheme import QP
from ndso.solvers import ExactQPSolver, SolveStatus

K = 4  # generalised coordinates of the synthetic motions
FD_H = 1e-6
HYP = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])


class Motion:
    """Points moving quadratically in θ (K,): p_i(θ) = a_i + B_i θ + ½ Q_i[θ, θ], exact J and J̇θ̇."""

    def __init__(self, a, B, Q):
        self.a, self.B, self.Q = np.asarray(a, float), np.asarray(B, float), np.asarray(Q, float)

    @classmethod
    def random(cls, rng, a, scale=0.3, translate_only=False):
        a = np.asarray(a, float)
        B = rng.normal(size=(len(a), 3, K)) * scale
        Q = rng.normal(size=(len(a), 3, K, K)) * scale
        Q = 0.5 * (Q + Q.transpose(0, 1, 3, 2))
        if translate_only:  # every point moves alike: segments keep their direction
            B[:] = B[0]
            Q[:] = 0.0
        return cls(a, B, Q)

    def points(self, th, dth) -> LinkPoints:
        P = self.a + self.B @ th + 0.5 * np.einsum("prjl,j,l->pr", self.Q, th, th)
        J = self.B + np.einsum("prjl,l->prj", self.Q, th)
        c = np.einsum("prjl,j,l->pr", self.Q, dth, dth)
        return LinkPoints(P, np.ascontiguousarray(J), c)


def geometry(obstacle=None, radii=(0.0, 0.0)) -> Geometry:
    """Link 0 = points 0–1; link 1 = points 2–3 (pair link–link) or ``obstacle`` (pair link–obstacle)."""
    if obstacle is None:
        kind, pk, obs = np.zeros(0, np.int64), LINK_LINK, np.zeros((0, OBS_DATA_WIDTH))
    else:
        kind, pk, obs = np.array([obstacle.kind]), LINK_OBSTACLE, obstacle.data()[None]
    return Geometry(np.array([0, 2]), np.array([1, 3]), np.array(radii, float), kind, obs, np.array([pk]),
                    np.array([0]), np.array([1 if obstacle is None else 0]))  # fmt: skip


def terms(geom, motion, th, dth):
    out = pair_terms_buffers(1, K)
    pair_terms(geom, motion.points(th, dth), dth, 0, out)
    return out.d[0], out.Jd[0].copy(), out.dd[0], out.jdot[0]


def check_derivatives(geom, motion, th, dth, tol=1e-6):
    d, Jd, dd, jdot = terms(geom, motion, th, dth)
    grad = np.array([(terms(geom, motion, th + FD_H * e, dth)[0] - terms(geom, motion, th - FD_H * e, dth)[0])
                     / (2 * FD_H) for e in np.eye(K)])  # fmt: skip
    # J̇_d θ̇ = d/dt J_d(θ(t)) θ̇ along θ(t) = θ + t θ̇ (θ̈ = 0)
    ahead, behind = terms(geom, motion, th + FD_H * dth, dth)[1], terms(geom, motion, th - FD_H * dth, dth)[1]
    jdot_fd = (ahead - behind) @ dth / (2 * FD_H)
    assert np.max(np.abs(Jd - grad)) < tol
    assert abs(dd - Jd @ dth) < 1e-12
    assert abs(jdot - jdot_fd) < tol * max(1.0, abs(jdot_fd))
    return d


def seg(motion, th, i0, i1):
    P = motion.points(th, np.zeros(K)).P
    return P[i0], P[i1]


def oracle_segment_segment(p1, q1, p2, q2):
    f = lambda z: np.linalg.norm(p1 + z[0] * (q1 - p1) - p2 - z[1] * (q2 - p2))  # noqa: E731
    return min(minimize(f, z0, bounds=[(0, 1), (0, 1)], method="L-BFGS-B", options={"ftol": 1e-15, "gtol": 1e-12}).fun
               for z0 in ([0.5, 0.5], [0, 0], [1, 1], [0, 1], [1, 0]))  # fmt: skip


def box_distance(p, box: Box):
    u = box.rotation.T @ (p - box.center)
    return np.linalg.norm(u - np.clip(u, -box.half_extents, box.half_extents))


# --- every geometry pair, at random states: distance against an oracle, J_d and J̇_dθ̇ against FD


@pytest.mark.parametrize("seed", range(6))
def test_segment_segment(seed):
    rng = np.random.default_rng(seed)
    m = Motion.random(rng, rng.normal(size=(4, 3)))
    th, dth = rng.normal(size=K) * 0.2, rng.normal(size=K)
    d = check_derivatives(geometry(radii=(0.05, 0.02)), m, th, dth)
    assert d == pytest.approx(oracle_segment_segment(*seg(m, th, 0, 1), *seg(m, th, 2, 3)) - 0.07, abs=1e-7)


def test_parallel_overlapping_segments():
    """Parallel segments that overlap (witness not unique): exact under motions that keep them parallel."""
    rng = np.random.default_rng(1)
    a = np.array([[0, 0, 0], [1, 0, 0], [0.3, 0.4, 0.1], [1.5, 0.4, 0.1]], float)
    m = Motion.random(rng, a, translate_only=True)
    m.B[2:] = rng.normal(size=(3, K)) * 0.3  # the second segment translates differently
    th, dth = np.zeros(K), rng.normal(size=K)
    d = check_derivatives(geometry(), m, th, dth)
    assert d == pytest.approx(np.hypot(0.4, 0.1), abs=1e-12)


def test_parallel_segments_end_to_end():
    """Collinear, disjoint: the witnesses are the facing endpoints."""
    rng = np.random.default_rng(2)
    a = np.array([[0, 0, 0], [1, 0, 0], [1.5, 0.0, 0.0], [2.5, 0.0, 0.0]], float)
    m = Motion.random(rng, a)
    th, dth = np.zeros(K), rng.normal(size=K)
    assert check_derivatives(geometry(), m, th, dth) == pytest.approx(0.5, abs=1e-12)


def test_witness_at_an_endpoint():
    """The closest point of segment 1 is its end q1 (clamped); of segment 2 an interior point."""
    rng = np.random.default_rng(3)
    a = np.array([[0, 0, 0], [1, 0, 0], [1.3, -1, 0.2], [1.3, 1, 0.2]], float)
    m = Motion.random(rng, a, scale=0.1)
    th, dth = np.zeros(K), rng.normal(size=K)
    assert check_derivatives(geometry(), m, th, dth) == pytest.approx(np.hypot(0.3, 0.2), abs=1e-12)


@pytest.mark.parametrize("where", [[0.5, 0.3, 0.1], [-0.4, 0.2, 0.0], [1.3, -0.2, 0.3]])
def test_segment_sphere(where):
    rng = np.random.default_rng(4)
    m = Motion.random(rng, np.array([[0, 0, 0], [1, 0, 0], [0, 0, 0], [0, 0, 0]], float), scale=0.1)
    ball = Sphere(where, 0.1)
    th, dth = np.zeros(K), rng.normal(size=K)
    d = check_derivatives(geometry(ball, (0.05, 0)), m, th, dth)
    p, q = seg(m, th, 0, 1)
    s = minimize_scalar(lambda s: np.linalg.norm(p + s * (q - p) - ball.center), bounds=(0, 1), method="bounded",
                        options={"xatol": 1e-12}).fun  # fmt: skip
    assert d == pytest.approx(s - 0.15, abs=1e-7)


@pytest.mark.parametrize("seed", range(3))
def test_segment_static_capsule(seed):
    rng = np.random.default_rng(10 + seed)
    m = Motion.random(rng, np.vstack([rng.normal(size=(2, 3)), np.zeros((2, 3))]))
    post = CapsuleObstacle(rng.normal(size=3), rng.normal(size=3), 0.03)
    th, dth = np.zeros(K), rng.normal(size=K)
    d = check_derivatives(geometry(post, (0.02, 0)), m, th, dth)
    assert d == pytest.approx(oracle_segment_segment(*seg(m, th, 0, 1), post.a, post.b) - 0.05, abs=1e-7)


BOX = Box([0.2, -0.1, 0.3], [0.3, 0.2, 0.1], rotation=np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]]))


@pytest.mark.parametrize(
    "ends",
    [
        [[-1.0, 0.0, 0.8], [1.0, 0.3, 0.9]],  # above the top face, crossing it: face witness, s interior
        [[0.9, 0.6, 0.8], [1.5, 1.0, 1.2]],  # beyond a corner: endpoint against a vertex
        [[0.6, -1.0, 0.5], [0.6, 1.0, 0.7]],  # across an edge region
        [[-0.2, -1.5, 0.32], [0.5, -0.9, 0.28]],  # beside a side face, endpoint witness
    ],
)
def test_segment_box(ends):
    rng = np.random.default_rng(5)
    m = Motion.random(rng, np.vstack([ends, np.zeros((2, 3))]), scale=0.05)
    th, dth = np.zeros(K), rng.normal(size=K)
    d = check_derivatives(geometry(BOX, (0.01, 0)), m, th, dth)
    p, q = seg(m, th, 0, 1)
    ref = minimize_scalar(lambda s: box_distance(p + s * (q - p), BOX), bounds=(0, 1), method="bounded",
                          options={"xatol": 1e-12}).fun  # fmt: skip
    assert d == pytest.approx(ref - 0.01, abs=1e-7)


def test_segment_parallel_to_a_box_face_translating():
    rng = np.random.default_rng(6)
    ends = np.array([[0.1, -0.1, 0.6], [0.3, -0.1, 0.6], [0, 0, 0], [0, 0, 0]])
    m = Motion.random(rng, ends, scale=0.05, translate_only=True)
    box = Box([0.2, -0.1, 0.3], [0.3, 0.2, 0.1])
    th, dth = np.zeros(K), rng.normal(size=K)
    assert check_derivatives(geometry(box), m, th, dth) == pytest.approx(0.2, abs=1e-12)


@pytest.mark.parametrize("translate_only", [False, True])
def test_segment_plane(translate_only):
    rng = np.random.default_rng(7)
    ends = np.array([[0.0, 0, 0.5], [0.4, 0.2, 0.5 if translate_only else 0.3], [0, 0, 0], [0, 0, 0]])
    m = Motion.random(rng, ends, scale=0.1, translate_only=translate_only)
    table = Plane([0, 0, 2.0], 0.2)  # z ≥ 0.1 after normalisation
    th, dth = np.zeros(K), rng.normal(size=K)
    d = check_derivatives(geometry(table, (0.02, 0)), m, th, dth)
    assert d == pytest.approx((0.5 if translate_only else 0.3) - 0.1 - 0.02, abs=1e-12)


def test_plane_distance_is_signed():
    m = Motion(np.array([[0, 0, -0.3], [1, 0, 0.2], [0, 0, 0], [0, 0, 0]], float), np.zeros((4, 3, K)),
               np.zeros((4, 3, K, K)))  # fmt: skip
    assert terms(geometry(Plane([0, 0, 1], 0.0)), m, np.zeros(K), np.zeros(K))[0] == pytest.approx(-0.3)


# --- random placements (Hypothesis)

coords = st.floats(-1.0, 1.0, allow_nan=False)
point = st.tuples(coords, coords, coords).map(np.array)


@HYP
@given(p=point, q=point, c=point, r=st.floats(0.0, 0.3), seed=st.integers(0, 10_000))
def test_random_sphere_placements(p, q, c, r, seed):
    rng = np.random.default_rng(seed)
    m = Motion.random(rng, np.vstack([p, q, np.zeros((2, 3))]), scale=0.2)
    th, dth = np.zeros(K), rng.normal(size=K)
    d = terms(geometry(Sphere(c, r)), m, th, dth)[0]
    s = np.linspace(0, 1, 2001)[:, None]
    sampled = np.min(np.linalg.norm(p + s * (q - p) - c, axis=1)) - r
    assert d <= sampled + 1e-12 and d >= sampled - np.linalg.norm(q - p) / 2000 - 1e-12


@HYP
@given(p=point, q=point, c=point, half=st.tuples(*[st.floats(0.05, 0.5)] * 3), seed=st.integers(0, 10_000))
@example(p=np.zeros(3), q=np.array([1e-9, 0.0, 0.0]), c=np.array([1.0, 0.0, 0.0]), half=(0.5, 0.5, 0.5), seed=0)
def test_random_box_placements(p, q, c, half, seed):
    box = Box(c, half)
    rng = np.random.default_rng(seed)
    m = Motion.random(rng, np.vstack([p, q, np.zeros((2, 3))]), scale=0.2)
    d = terms(geometry(box), m, np.zeros(K), np.zeros(K))[0]
    s = np.linspace(0, 1, 2001)
    sampled = min(box_distance(p + v * (q - p), box) for v in s)
    assert d <= sampled + 1e-12 and d >= sampled - np.linalg.norm(q - p) / 2000 - 1e-12


@HYP
@given(ends=st.lists(point, min_size=4, max_size=4), seed=st.integers(0, 10_000))
def test_random_segment_pairs_gradient(ends, seed):
    """Where d is smooth (two FD steps agree), J_d is its gradient."""
    rng = np.random.default_rng(seed)
    m = Motion.random(rng, np.array(ends), scale=0.2)
    geom = geometry()
    th, dth = np.zeros(K), rng.normal(size=K)
    d, Jd, _, _ = terms(geom, m, th, dth)

    def grad(h):
        return np.array([(terms(geom, m, th + h * e, dth)[0] - terms(geom, m, th - h * e, dth)[0]) / (2 * h)
                         for e in np.eye(K)])  # fmt: skip

    g1, g2 = grad(1e-5), grad(1e-6)
    if d > 1e-3 and np.max(np.abs(g1 - g2)) < 1e-7:
        assert np.max(np.abs(Jd - g2)) < 1e-6


# --- whole arms: capsules from the chains, every obstacle kind


SYSTEM = dual_arm(separation=0.6)
OBSTACLES = [
    Sphere([0.3, 0.2, 0.8], 0.1, "ball"),
    Box([0.3, -0.3, 0.5], [0.1, 0.2, 0.15], name="crate"),
    Plane([0, 0, 1], 0.2, "table"),
    CapsuleObstacle([0.5, 0, 0.2], [0.5, 0.3, 1.2], 0.05, "post"),
]
MODEL = CollisionModel(SYSTEM, OBSTACLES)


def test_default_pairs_of_two_pa10s():
    """PA10: three links of non-zero length per arm; 3×3 arm–arm, 1 self pair per arm, 6×4 arm–obstacle."""
    assert MODEL.link_names == ("L.link3", "L.link5", "L.link7", "R.link3", "R.link5", "R.link7")
    assert len(MODEL.pairs) == 9 + 2 + 24
    assert ("L.link3", "L.link7") in MODEL.pairs and ("L.link3", "L.link5") not in MODEL.pairs


@pytest.mark.parametrize("seed", range(4))
def test_arm_distances_against_finite_differences(seed):
    rng = np.random.default_rng(seed)
    n = SYSTEM.n_joints
    q, dq = rng.uniform(-1.5, 1.5, n), rng.normal(size=n)
    t = measure(MODEL, q, dq)
    grad = np.stack([(measure(MODEL, q + FD_H * e, dq).d - measure(MODEL, q - FD_H * e, dq).d) / (2 * FD_H)
                     for e in np.eye(n)], axis=1)  # fmt: skip
    jdot = (measure(MODEL, q + FD_H * dq, dq).Jd - measure(MODEL, q - FD_H * dq, dq).Jd) @ dq / (2 * FD_H)
    assert np.max(np.abs(t.Jd - grad)) < 1e-6
    assert np.max(np.abs(t.jdot - jdot)) < 1e-6 * max(1.0, np.max(np.abs(jdot)))
    assert np.allclose(t.dd, t.Jd @ dq, atol=1e-12)


@pytest.mark.parametrize("seed", range(6))
def test_broad_phase_keeps_every_pair_within_the_influence_distance(seed):
    rng = np.random.default_rng(seed)
    q = rng.uniform(-2.0, 2.0, SYSTEM.n_joints)
    dq = np.zeros_like(q)
    every = measure(MODEL, q, dq).d
    for influence in (0.05, 0.2, 0.6):
        idx, t = close_pairs(MODEL, q, dq, influence)
        assert idx.tolist() == np.flatnonzero(every <= influence).tolist()
        assert np.allclose(t.d, every[idx])


def test_model_refuses_bad_names_and_geometry():
    with pytest.raises(ConfigError, match="unknown link or obstacle 'L.link9'.*known: L.link3"):
        CollisionModel(SYSTEM, OBSTACLES, pairs=[("L.link9", "ball")])
    with pytest.raises(ConfigError, match="radius must be a finite number >= 0"):
        Sphere([0, 0, 0], -0.1)
    with pytest.raises(ConfigError, match="radius must be a finite number >= 0"):
        LinkCapsule("L", "L.link3", 2, 3, -0.01)
    with pytest.raises(ConfigError, match="half_extents must be > 0"):
        Box([0, 0, 0], [0.1, 0.0, 0.1])
    with pytest.raises(ConfigError, match="normal must be a non-zero vector"):
        Plane([0, 0, 0], 0.0)
    with pytest.raises(ConfigError, match="names must be unique"):
        CollisionModel(SYSTEM, [Sphere([0, 0, 0], 0.1, "x"), Sphere([1, 0, 0], 0.1, "x")])


# --- the barrier rows in a sampled closed loop (exact solver)

ARM = MultiArm([pa10_chain()])
Q0 = np.array([0, -np.pi / 4, 0, np.pi / 2, 0, -np.pi / 4, 0])
F0 = ARM.arms[0].position(Q0)


def drive(model, target, avoid, duration=2.0, dt=1e-3):
    """A PD pull of the end-effector to ``target`` with θ̈ held over each period: (min d, miss, rows given up).

    ``avoid`` None runs without rows. min d is over every pair and sampling instant.
    """
    solver = ExactQPSolver()
    q, dq, d_min, given_up = Q0.copy(), np.zeros(7), np.inf, set()
    for _ in range(int(round(duration / dt))):
        f, J, Jd = ARM.kinematics(q, dq)
        h = 9.0 * (target - f) - 6.0 * (J @ dq) - Jd @ dq  # r̈ wanted
        qp = QP(np.eye(7), 2.0 * dq, J, h, np.full(7, -6.0), np.full(7, 6.0))
        if avoid is not None:
            qp = with_rows(qp, avoidance_rows(ARM, model, q, dq, avoid))
        sol = solver.solve(qp)
        given_up |= {v.constraint for v in sol.violations if not v.constraint.startswith("task row")}
        q, dq = q + dt * dq + 0.5 * dt * dt * sol.x, dq + dt * sol.x
        d_min = min(d_min, float(measure(model, q, dq).d.min()))
    return d_min, float(np.linalg.norm(ARM.arms[0].position(q) - target)), given_up


def test_barrier_stops_an_arm_commanded_into_a_sphere():
    """The end-effector is driven straight through a sphere: without rows it penetrates, with them d ≥ d_safe."""
    target = F0 + np.array([0.4, 0.0, 0.0])
    model = CollisionModel(ARM, [Sphere(F0 + np.array([0.2, 0.0, 0.0]), 0.05, "ball")])
    free_min, free_miss, _ = drive(model, target, None)
    assert free_min < 0.0 and free_miss < 0.05  # reaches the target, through the ball
    avoid = AvoidanceSettings()
    safe_min, safe_miss, given_up = drive(model, target, avoid)
    assert not given_up
    assert safe_min >= avoid.margin - 1e-6
    assert safe_miss > 0.1  # the ball is in the way: the task gives way, the margin does not


@settings(max_examples=4, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    along=st.floats(0.28, 0.38),
    off=st.tuples(st.floats(-0.06, 0.06), st.floats(-0.06, 0.06)),
    radius=st.floats(0.02, 0.08),
)
def test_random_obstacle_placements_are_never_penetrated(along, off, radius):
    """A sphere anywhere near the straight path: held at d_safe, or the instants it is given up are named."""
    center = F0 + np.array([along, off[0], off[1]])
    model = CollisionModel(ARM, [Sphere(center, radius, "ball")])
    avoid = AvoidanceSettings(influence=0.15)
    assume(measure(model, Q0, np.zeros(7)).d.min() >= avoid.influence)  # else: not this test's question
    d_min, _, given_up = drive(model, F0 + np.array([0.5, 0.0, 0.0]), avoid, duration=1.0)
    if given_up:  # the QP could not keep the margin: the pair is named, never silently crossed
        assert given_up <= set(model.pair_names)
    else:
        assert d_min >= avoid.margin - 1e-6


def test_avoidance_settings_are_checked():
    with pytest.raises(ConfigError, match="margin d_safe"):
        AvoidanceSettings(margin=-0.01)
    with pytest.raises(ConfigError, match="must exceed the margin"):
        AvoidanceSettings(margin=0.3, influence=0.2)
    with pytest.raises(ConfigError, match="barrier gain k1"):
        AvoidanceSettings(k1=0.0)


# --- set-up checks that need the robot


def test_validation_functions_give_one_clear_line():
    from ndso.collision import check_bases_clear, check_initial_clearance, check_margin, check_pair_names, check_radius
    from ndso.collision.validate import point_clearance

    base = SYSTEM.arms[0].frame_origins(np.zeros(7))[0]
    with pytest.raises(ConfigError, match=r"obstacle 'block' encloses the base of arm 'L'.*0.1 m inside"):
        check_bases_clear(SYSTEM, [Box(base, [0.1, 0.2, 0.3], name="block")])
    check_bases_clear(SYSTEM, OBSTACLES)  # the shipped scene is clear of both bases
    with pytest.raises(ConfigError, match=r"collision margin d_safe \[m\].*got -0.01"):
        check_margin(-0.01)
    assert check_margin(0.02) == 0.02
    with pytest.raises(ConfigError, match=r"unknown link or obstacle 'R.link4'.*known: L.link3"):
        check_pair_names(MODEL.link_names + MODEL.obstacle_names, [("R.link4", "ball")])
    with pytest.raises(ConfigError, match=r"capsule 'x': radius must be a finite number >= 0 \[m\], got -1.0"):
        check_radius("capsule 'x'", -1)
    q0 = np.zeros(SYSTEM.n_joints)  # both PA10s upright, 0.6 m apart
    check_initial_clearance(MODEL, q0, 0.02)
    with pytest.raises(ConfigError, match=r"at θ\(0\) the pair 'L.link3 / R.link3' is 0.5 m apart"):
        check_initial_clearance(CollisionModel(SYSTEM, pairs=[("L.link3", "R.link3")]), q0, 0.6)
    # every pair inside the margin at once, closest first, so that one edit can deal with all of them:
    # three pairs 0.5 m apart and one 0.68 m apart
    pairs = [("L.link3", "R.link7"), ("L.link3", "R.link3"), ("L.link5", "R.link5"), ("L.link7", "R.link7")]
    with pytest.raises(ConfigError) as err:
        check_initial_clearance(CollisionModel(SYSTEM, pairs=pairs), q0, 0.55)
    text = str(err.value)
    assert "3 pairs are inside the collision margin 0.55 m: 'L.link3 / R.link3' (0.5 m)" in text
    assert "'L.link7 / R.link7' (0.5 m)" in text and "'L.link3 / R.link7'" not in text  # 0.68 m: clear
    model = CollisionModel(SYSTEM, pairs=pairs)
    far = dict(zip(model.pair_names, measure(model, q0, np.zeros_like(q0)).d, strict=True))["L.link3 / R.link7"]
    assert 0.55 < far < 0.7
    with pytest.raises(ConfigError) as err:
        check_initial_clearance(model, q0, 0.7)
    assert str(err.value).index("'L.link7 / R.link7'") < str(err.value).index(f"'L.link3 / R.link7' ({far:.4g} m)")
    # the signed point distance of every kind
    assert point_clearance(Sphere([0, 0, 0], 0.5), [1.0, 0, 0]) == pytest.approx(0.5)
    assert point_clearance(Box([0, 0, 0], [1, 1, 1]), [0.5, 0, 0]) == pytest.approx(-0.5)
    assert point_clearance(Box([0, 0, 0], [1, 1, 1]), [2.0, 2.0, 0]) == pytest.approx(np.sqrt(2))
    assert point_clearance(Plane([0, 0, 1], 0.2), [0, 0, 0.0]) == pytest.approx(-0.2)
    post = CapsuleObstacle([0, 0, 0], [0, 0, 1], 0.1)
    assert point_clearance(post, [0.5, 0, 2.0]) == pytest.approx(np.hypot(0.5, 1) - 0.1)


def test_network_solves_an_avoidance_qp_like_the_exact_solver():
    """A PA10 pushed towards a sphere already inside the margin, height held: the barrier binds; LVI-PDNN = exact."""
    from ndso.solvers import LVIPDNNSolver

    model = CollisionModel(ARM, [Sphere(F0 + np.array([0.13, 0.0, 0.02]), 0.05, "ball")])
    dq = np.linalg.pinv(ARM.kinematics(Q0)[1]) @ np.array([0.1, 0.0, 0.0])  # 0.1 m/s towards the ball
    f, J, Jd = ARM.kinematics(Q0, dq)
    rows = avoidance_rows(ARM, model, Q0, dq)
    push = 10.0 * -rows.A.sum(axis=0)  # the objective's dᵀx rewards d̈ < 0: straight at the ball
    qp = with_rows(QP(np.eye(7), push, J[2:], -(Jd @ dq)[2:], np.full(7, -6.0), np.full(7, 6.0)), rows)
    exact = ExactQPSolver().solve(qp)
    assert exact.status is SolveStatus.SOLVED and np.any(exact.mu > 1e-3)  # a row binds
    net = LVIPDNNSolver().solve(qp)
    assert net.status is SolveStatus.SOLVED
    assert np.max(np.abs(net.x - exact.x)) < 1e-6 and np.max(np.abs(net.mu - exact.mu)) < 1e-6
    assert net.kkt_residual(qp) < 1e-8


def test_barrier_keeps_two_arms_apart_when_their_paths_cross():
    """Two PA10s told to swap end-effector positions: without rows their hands meet, with them d ≥ d_safe."""
    from ndso.robot import mirror_configuration

    system = dual_arm(separation=1.0)
    q0 = np.concatenate([Q0, mirror_configuration(Q0)])
    f0 = system.positions(q0)
    target = np.concatenate([f0[3:] + [0, 0, 0.05], f0[:3] - [0, 0, 0.05]])
    model = CollisionModel(system, pairs=[(a, b) for a in ("L.link5", "L.link7") for b in ("R.link5", "R.link7")])
    solver, dt = ExactQPSolver(), 1e-3

    def run(avoid):
        q, dq, d_min, given_up = q0.copy(), np.zeros(14), np.inf, set()
        for _ in range(2000):
            f, J, Jd = system.kinematics(q, dq)
            qp = QP(np.eye(14), 2.0 * dq, J, 3.0 * (target - f) - 4.0 * (J @ dq) - Jd @ dq, np.full(14, -6.0),
                    np.full(14, 6.0), 0, (0, 7, 14))  # fmt: skip
            if avoid is not None:
                qp = with_rows(qp, avoidance_rows(system, model, q, dq, avoid))
            sol = solver.solve(qp)
            given_up |= {v.constraint for v in sol.violations if not v.constraint.startswith("task row")}
            q, dq = q + dt * dq + 0.5 * dt * dt * sol.x, dq + dt * sol.x
            d_min = min(d_min, float(measure(model, q, dq).d.min()))
        return d_min, given_up

    assert run(None)[0] < 0.0
    avoid = AvoidanceSettings()
    d_min, given_up = run(avoid)
    assert not given_up and d_min >= avoid.margin - 1e-6


def test_rows_are_the_barrier_of_the_close_pairs():
    """Row r of A x ≤ b is −J_d x ≤ J̇_dθ̇ + k₁ḋ + k₂(d − d_safe) for exactly the pairs with d ≤ influence."""
    rng = np.random.default_rng(11)
    q, dq = rng.uniform(-1.5, 1.5, SYSTEM.n_joints), rng.normal(size=SYSTEM.n_joints)
    avoid = AvoidanceSettings(margin=0.03, influence=0.4, k1=7.0, k2=30.0)
    rows = avoidance_rows(SYSTEM, MODEL, q, dq, avoid)
    t = measure(MODEL, q, dq)
    near = np.flatnonzero(t.d <= avoid.influence)
    assert rows.n_rows == len(near) > 0 and rows.pairs.tolist() == near.tolist()
    assert np.allclose(rows.A, -t.Jd[near], atol=1e-15)
    assert np.allclose(rows.b, t.jdot[near] + 7.0 * t.dd[near] + 30.0 * (t.d[near] - 0.03), atol=1e-12)
    assert rows.labels == tuple(MODEL.pair_names[k] for k in near)
    with pytest.raises(ConfigError, match="built for another system"):
        avoidance_rows(dual_arm(), MODEL, q, dq)


@HYP
@given(
    centre=st.tuples(st.floats(-1, 1), st.floats(-1, 1), st.floats(0, 1.5)).map(np.array),
    size=st.floats(0.02, 0.4),
    influence=st.floats(0.01, 0.8),
    seed=st.integers(0, 10_000),
)
def test_broad_phase_never_drops_a_close_pair(centre, size, influence, seed):
    """Random obstacles of every kind and random configurations: the kept pairs are exactly those with d ≤ influence."""
    obstacles = [
        Sphere(centre, size, "s"),
        Box(centre[::-1], [size, 0.5 * size, 2 * size], name="b"),
        CapsuleObstacle(centre, centre + size, 0.5 * size, "c"),
        Plane([0, 0, 1], centre[2] - 1.0, "p"),
    ]
    model = CollisionModel(SYSTEM, obstacles)
    q = np.random.default_rng(seed).uniform(-2.0, 2.0, SYSTEM.n_joints)
    every = measure(model, q, np.zeros_like(q)).d
    idx, _ = close_pairs(model, q, np.zeros_like(q), influence)
    assert idx.tolist() == np.flatnonzero(every <= influence).tolist()
