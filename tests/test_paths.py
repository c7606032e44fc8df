"""Every path is closed, starts where it should, and its derivatives are consistent."""

import numpy as np
import pytest

from ndso import PathError, ShapeError
from ndso.paths import (
    FunctionPath,
    MirroredPath,
    ScaledPath,
    WaypointPath,
    circle,
    number_47,
    pentagram,
)

START = np.array([-0.44, 0.0, 1.06])


def _star():
    return pentagram(START)


PATHS = {
    "pentagram": _star,
    "47": lambda: number_47(START),
    "circle": lambda: circle(START, 0.05, 3.0),
    "coupled": lambda: ScaledPath(_star(), [1, 0.5, 0.5], START + [0.9, 0, 0]),
    "mirrored": lambda: MirroredPath(pentagram(START, u_axis=[1, 0, 0]), START * [-1, 1, 1]),
    "waypoints": lambda: WaypointPath(START + [[0, 0, 0], [0.05, 0, 0], [0.05, 0.05, 0.02]], 2.0, close=True),
    "function": lambda: FunctionPath(
        lambda t: START + 0.02 * np.column_stack([np.sin(np.pi * t) ** 2, 0 * t, 0 * t]),
        lambda t: 0.02 * np.column_stack([np.pi * np.sin(2 * np.pi * t), 0 * t, 0 * t]),
        lambda t: 0.02 * np.column_stack([2 * np.pi**2 * np.cos(2 * np.pi * t), 0 * t, 0 * t]),
        1.0,
    ),
}


@pytest.fixture(params=sorted(PATHS))
def path(request):
    return request.param, PATHS[request.param]()


def test_closed_and_starts_at_given_point(path):
    name, p = path
    r0, rT = p.evaluate(0.0)[0], p.evaluate(p.duration)[0]
    assert np.linalg.norm(rT - r0) < 1e-12
    expected = START * [-1, 1, 1] if name == "mirrored" else START + ([0.9, 0, 0] if name == "coupled" else 0)
    np.testing.assert_allclose(r0, expected, atol=1e-15)


def test_derivatives_match_finite_differences(path):
    _, p = path
    h = 1e-6
    t = np.linspace(h, p.duration - h, 397)
    r, dr, ddr = p.evaluate(t)
    rp, drp, _ = p.evaluate(t + h)
    rm, drm, _ = p.evaluate(t - h)
    np.testing.assert_allclose((rp - rm) / (2 * h), dr, atol=1e-7 * max(1, np.abs(dr).max()))
    np.testing.assert_allclose((drp - drm) / (2 * h), ddr, atol=1e-6 * max(1, np.abs(ddr).max()))


@pytest.mark.parametrize("name", ["pentagram", "47", "waypoints", "coupled"])
def test_strokes_rest_at_both_ends(name):
    p = PATHS[name]()
    for t in (0.0, p.duration):
        _, dr, ddr = p.evaluate(t)
        assert np.abs(dr).max() < 1e-12 and np.abs(ddr).max() < 1e-12


def test_circle_starts_at_rest_but_accelerates():
    p = PATHS["circle"]()
    _, dr, ddr = p.evaluate(0.0)
    assert np.abs(dr).max() < 1e-15 and np.linalg.norm(ddr) > 1e-3


def test_coupled_accelerations_are_scaled():
    base, coupled = _star(), PATHS["coupled"]()
    t = np.linspace(0, 4, 50)
    np.testing.assert_allclose(coupled.evaluate(t)[2], base.evaluate(t)[2] * [1, 0.5, 0.5], atol=1e-14)


def test_pentagram_geometry():
    p = pentagram(START, radius=0.1, u_axis=[0, 1, 0], v_axis=[0, 0, 1])
    v = p.waypoints
    sides = np.linalg.norm(np.diff(v, axis=0), axis=1)
    np.testing.assert_allclose(sides, 2 * 0.1 * np.sin(2 * np.pi / 5), rtol=1e-12)
    np.testing.assert_allclose(v[:, 0], START[0])  # lies in the y-z plane
    np.testing.assert_allclose(v[0], START)
    np.testing.assert_allclose(p.stroke_durations, 0.8)


def test_bad_paths_are_rejected():
    with pytest.raises(PathError, match="not closed"):
        WaypointPath(START + [[0, 0, 0], [0.05, 0, 0]], 1.0)
    with pytest.raises(PathError, match=r"shape \(k >= 2, 3\)"):
        WaypointPath([[0, 0]], 1.0)
    with pytest.raises(ShapeError, match="finite"):
        WaypointPath([[0, 0, 0], [np.nan, 0, 0], [0, 0, 0]], 1.0)
    with pytest.raises(PathError, match="orthonormal"):
        pentagram(START, u_axis=[1, 1, 0])
    from ndso import ConfigError

    with pytest.raises(ConfigError, match="positive"):
        pentagram(START, radius=-0.1)
    with pytest.raises(PathError, match="starts at"):
        pentagram(START).check_starts_at(START + [0.01, 0, 0], arm="L")
    with pytest.raises(PathError, match="not closed"):
        FunctionPath(
            lambda t: np.column_stack([t, t, t]), lambda t: np.ones((len(t), 3)), lambda t: np.zeros((len(t), 3)), 1.0
        )


def test_zero_length_stroke_holds_its_point():
    p = WaypointPath(START + [[0, 0, 0], [0, 0, 0], [0.05, 0, 0], [0, 0, 0]], 3.0)
    r, dr, _ = p.evaluate(np.linspace(0, p.stroke_starts[1], 20))
    np.testing.assert_allclose(r, np.tile(START, (20, 1)), atol=1e-15)
    assert np.all(np.isfinite(dr))
