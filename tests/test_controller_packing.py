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
