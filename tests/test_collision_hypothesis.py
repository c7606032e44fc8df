"""Hypothesis: two arms whose hands' paths cross, random offsets, phases, speeds and barrier stiffness.

Whole sampled-data runs of the scheme with avoidance (the exact solver). Either no row was ever
given up, and then no pair comes closer than d_safe − 1e-6 m at any instant; or rows were given up,
and then every such instant is reported (infeasible, named, counted, outcome not ok), the rows
there really could not be met within the limits, and no pair went below the margin before the
first of them.
"""

import copy
import os
from dataclasses import replace

import numpy as np
from hypothesis import HealthCheck, assume, example, given, settings
from hypothesis import strategies as st

from ndso.collision import avoidance_rows, with_rows
from ndso.collision.monitor import DISTANCE_TOL
from ndso.config import build_experiment, load_experiment
from ndso.outcome import INFEASIBLE, classify
from ndso.scheme import build_qp
from ndso.solvers.exact import INFEASIBLE_TOL, inequality_excess

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CROSSING_AVOID = os.path.join(ROOT, "examples", "crossing_arms_avoid.yaml")
BASE = load_experiment(CROSSING_AVOID).spec

# each example is a whole run of ~1 s at 1 ms periods (a few seconds): few examples, no deadline
RUNS = settings(max_examples=2, deadline=None, suppress_health_check=[HealthCheck.too_slow])

coords = st.floats(-0.05, 0.05)


def crossing_run(reach, lateral, phases, stroke, omega, influence):
    """The shipped two-PA10 crossing with the given strokes and barrier; run until just after the crossing.

    ``reach`` (2,) [m]: how far each hand goes towards the other arm (L along +x, R along −x);
    ``lateral`` (4,) [m]: the y, z offsets of L's and R's turning points; ``phases`` (2,) [s]: how
    long each hand holds before it starts; ``stroke`` [s]: the time of each stroke; ``omega``
    [1/s]: critically damped barrier, k₁ = 2ω, k₂ = ω²; ``influence`` [m].
    """
    spec = copy.deepcopy(BASE)
    (y_l, z_l, y_r, z_r), (ph_l, ph_r) = lateral, phases
    for arm, ph, end in (("L", ph_l, [reach[0], y_l, z_l]), ("R", ph_r, [-reach[1], y_r, z_r])):
        spec["paths"][arm] = {"waypoints": [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], end, [0.0, 0.0, 0.0]],
                              "durations": [ph, stroke, stroke]}  # fmt: skip
    spec["simulation"]["duration"] = max(phases) + 2.0 * stroke
    spec["collision"].update(k1=2.0 * omega, k2=omega * omega, influence=influence)
    exp = build_experiment(spec)
    exp.options = replace(exp.options, duration=max(phases) + stroke + 0.25)  # out, past the crossing, not back
    return exp, exp.run()


def references_cross(exp) -> bool:
    """Whether the hands' reference paths come within contact (the links' radii) of one another."""
    t = np.arange(0.0, exp.options.duration, 1e-3)
    r = exp.task.sample_paths(t)[0]
    radius = max(c.radius for c in exp.collision.model.links)
    return bool(np.min(np.linalg.norm(r[:, :3] - r[:, 3:], axis=1)) < 2.0 * radius)


@RUNS
@given(
    reach=st.tuples(st.floats(0.3, 0.45), st.floats(0.3, 0.45)),
    lateral=st.tuples(coords, coords, coords, coords),
    phases=st.tuples(st.floats(0.01, 0.25), st.floats(0.01, 0.25)),
    stroke=st.floats(0.5, 0.9),
    omega=st.floats(10.0, 50.0),
    influence=st.floats(0.07, 0.3),
)
@example(reach=(0.4, 0.4), lateral=(0.02, 0.0, -0.01, 0.0), phases=(0.02, 0.02), stroke=0.8, omega=10.0,
         influence=0.3)  # fmt: skip  # the file's barrier: every row met
@example(reach=(0.4, 0.4), lateral=(0.02, 0.0, -0.01, 0.0), phases=(0.02, 0.02), stroke=0.8, omega=50.0,
         influence=0.07)  # fmt: skip  # a stiff barrier that appears too late to brake: rows given up
def test_random_crossing_paths_are_never_penetrated_unless_reported(reach, lateral, phases, stroke, omega, influence):
    exp, res = crossing_run(reach, lateral, phases, stroke, omega, influence)
    assume(references_cross(exp))  # else the hands never had to keep apart: not this test's question
    margin = exp.collision.settings.margin
    rec = res.collision
    below = np.flatnonzero(rec.distance < margin - DISTANCE_TOL)
    given = np.flatnonzero(rec.given_up > 0)
    c = res.metrics.collision
    assert c.rows_given_up == given.size and c.below_floor == below.size
    if given.size == 0:
        assert rec.distance.min() >= margin - DISTANCE_TOL and below.size == 0
        return
    # rows given up: reported at every such instant, and the run is not a success
    assert np.all(res.infeasible[given])
    oc = classify(res)
    assert not oc.ok and INFEASIBLE in oc.flags
    # no pair went below the margin before the first row was given up
    assert below.size == 0 or below[0] >= given[0]
    # the first instant given up really could not keep its rows within the limits
    i = int(given[0])
    q, dq = res.q[i], res.dq[i]
    system, model = exp.task.system, exp.collision.model
    qp = with_rows(build_qp(exp.task, exp.settings, rec.t[i], q, dq),
                   avoidance_rows(system, model, q, dq, exp.collision.settings))  # fmt: skip
    assert np.max(inequality_excess(qp)) > INFEASIBLE_TOL * (1.0 + np.max(np.abs(qp.b)))
