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
    """float64 C-contiguous vectors (writable or read-only) take the compiled step's one signature;
    lists, other dtypes and strided views are converted (the same θ̈, nothing compiled on the way);
    wrong shapes and non-numbers are one ShapeError each, not raised inside Numba's dispatch error."""
    import pytest

    from ndso import ShapeError
    from ndso.controller import _core, _step_at

    task = paper_pentagram()
    ref = simulate(task, None, "exact", SimulationOptions(duration=0.3))
    q, dq = ref.q[-1].copy(), ref.dq[-1].copy()
    want = Controller(task).step(0.3, q, dq)
    assert np.all(np.abs(want) < 5.0)  # a state on the path: no joint at its acceleration bound
    compiled = (len(_step_at.signatures), len(_core.signatures))
    frozen_q, frozen_dq = q.copy(), dq.copy()
    frozen_q.setflags(write=False)
    frozen_dq.setflags(write=False)
    fast = Controller(task)
    np.testing.assert_array_equal(fast.step(0.3, frozen_q, frozen_dq), want)
    np.testing.assert_array_equal(fast.step(0.3, q, dq), Controller(task).step(0.3, q, dq, out=np.empty(14)))
    assert not fast._converting  # read-only arrays matched the signature
    strided = np.empty((14, 2))
    strided[:, 0] = q
    out = np.empty((14, 3))[:, 1]
    cases = [((0.3, list(q), tuple(dq)), {}), ((0.3, strided[:, 0], dq), {}), ((np.array(0.3), q, dq), {}),
             ((0.3, q, dq), {"out": out})]
    for args, kw in cases:
        ctl = Controller(task)
        np.testing.assert_array_equal(ctl.step(*args, **kw), want)
        np.testing.assert_array_equal(ctl.step(0.3, q, dq), Controller(task).step(0.3, q, dq, out=np.empty(14)))
    assert Controller(task).step(0.3, q, dq, out=out) is out
    np.testing.assert_array_equal(out, want)
    q32 = q.astype(np.float32)
    np.testing.assert_array_equal(Controller(task).step(0.3, q32, dq),
                                  Controller(task).step(0.3, q32.astype(float), dq))  # fmt: skip
    np.testing.assert_array_equal(Controller(task).step(np.float32(0.25), q, dq),
                                  Controller(task).step(float(np.float32(0.25)), q, dq))  # fmt: skip
    assert (len(_step_at.signatures), len(_core.signatures)) == compiled  # nothing else was compiled
    frozen_out = np.empty(14)
    frozen_out.setflags(write=False)
    bad = [({"q": q[:7]}, r"q and dq must have shape \(14,\)"), ({"dq": np.zeros(15)}, "q and dq"),
           ({"q": np.zeros((14, 1))}, r"shape \(14,\)"), ({"q": "abc"}, "q must be numeric"),
           ({"dq": np.array(["a"] * 14)}, "dq must be numeric"), ({"out": np.empty(3)}, "out must have shape"),
           ({"out": [0.0] * 14}, "got list"), ({"out": np.empty(14, np.float32)}, "float32"),
           ({"out": frozen_out}, "writable"), ({"t": "x"}, "t must be a finite time"),
           ({"t": float("nan")}, "t must be a finite time"), ({"dq": np.full(14, np.inf)}, "dq must be finite")]
    for kw, message in bad:
        args = {"t": 0.3, "q": q, "dq": dq} | kw
        with pytest.raises(ShapeError, match=message) as info:
            Controller(task).step(**args)
        assert "matching definition" not in repr(info.value.__context__)  # not raised while handling Numba's
