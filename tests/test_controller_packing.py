"""The controller's one-buffer packing: the step from Python is the compiled step on the same arrays."""

import numpy as np

from ndso import Controller, SimulationOptions, simulate
from ndso.controller import _step_at
from ndso.tasks import paper_pentagram


def test_packed_step_is_the_step_on_the_views():
    task = paper_pentagram()
    ref = simulate(task, None, "exact", SimulationOptions(duration=0.2))
    packed, views = Controller(task), Controller(task)
    for name in ("_paths", "_rows", "_flat", "_zo", "_frames"):
        arr = getattr(packed, name)
        assert np.shares_memory(arr, packed._buf) and arr.flags.c_contiguous, name
    a, b = np.empty(task.system.n_joints), np.empty(task.system.n_joints)
    for i in range(len(ref.t)):
        t, q, dq = float(ref.t[i]), ref.q[i].copy(), ref.dq[i].copy()
        packed.step(t, q, dq, out=a)
        it = _step_at(t, q, dq, views._paths, views._rows, views._flat, views._zo, views._frames, views._ints, b)
        assert it >= 0
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(packed._flat, views._flat)  # warm start, history: the same state
    assert np.any(a != 0.0)


def test_other_inputs_are_converted_and_bad_ones_named():
    """float64 C-contiguous vectors take the compiled step's one signature; lists, other dtypes and
    strided views are converted (the same θ̈); wrong shapes and non-numbers are one ShapeError each."""
    import pytest

    from ndso import ShapeError
    from ndso.controller import _step_packed

    task = paper_pentagram()
    ref = simulate(task, None, "exact", SimulationOptions(duration=0.3))
    q, dq = ref.q[-1].copy(), ref.dq[-1].copy()
    want = Controller(task).step(0.3, q, dq)
    assert np.all(np.abs(want) < 5.0)  # a state on the path: no joint at its acceleration bound
    strided = np.empty((14, 2))
    strided[:, 0] = q
    out = np.empty((14, 3))[:, 1]
    for args, kw in (((0.3, list(q), tuple(dq)), {}), ((0.3, strided[:, 0], dq), {}),
                     ((np.float64(0.3), q, dq), {}), ((0.3, q, dq), {"out": out})):  # fmt: skip
        np.testing.assert_array_equal(Controller(task).step(*args, **kw), want)
    np.testing.assert_array_equal(Controller(task).step(0.3, q.astype(np.float32), dq), Controller(task).step(
        0.3, q.astype(np.float32).astype(float), dq))  # fmt: skip
    assert Controller(task).step(0.3, q, dq, out=out) is out
    np.testing.assert_array_equal(out, want)
    assert len(_step_packed.signatures) == 1  # nothing else was compiled on the way
    bad = [({"q": q[:7]}, r"q and dq must have shape \(14,\)"), ({"dq": np.zeros(15)}, "q and dq"),
           ({"q": np.zeros((14, 1))}, r"q must have shape \(14\)"), ({"q": "abc"}, "q must be numeric"),
           ({"out": np.empty(3)}, "out must have shape"), ({"out": [0.0] * 14}, "got list"),
           ({"out": np.empty(14, np.float32)}, "float32"), ({"t": "x"}, "t must be a finite time"),
           ({"t": float("nan")}, "t must be a finite time"), ({"dq": np.full(14, np.inf)}, "dq must be finite")]
    for kw, message in bad:
        args = {"t": 0.3, "q": q, "dq": dq} | kw
        with pytest.raises(ShapeError, match=message):
            Controller(task).step(**args)
