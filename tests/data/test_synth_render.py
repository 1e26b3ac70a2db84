"""Ray casting of the synthetic scenes: exact geometry, real parallax, depth range."""

from __future__ import annotations

import numpy as np
import pytest

from sedift_data.synth import make_scene, make_true_rig
from sedift_data.synth._render import RigRenderer
from sedift_data.synth._scene import Quad, Scene

X, Y = np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])


@pytest.fixture(scope="module")
def renderer() -> RigRenderer:
    return RigRenderer(make_true_rig(0))


def _quad(centre: tuple[float, float, float], half: float, material: str) -> Quad:
    return Quad(
        centre=np.array(centre),
        e1=X,
        e2=Y,
        half_u=half,
        half_v=half,
        material=material,
        colour=np.array([0.5, 0.5, 0.5]),
        sun_factor=0.0,
    )


def test_a_fronto_parallel_quad_is_cast_exactly(renderer: RigRenderer) -> None:
    quad = Quad(
        centre=np.array([0.3, -0.2, 5.0]),
        e1=X,
        e2=Y,
        half_u=0.5,
        half_v=0.4,
        material="facade",
        colour=np.array([0.5, 0.5, 0.5]),
    )
    hits = renderer.cast_rgb(Scene(category="test", quads=(quad,), sky_colour=np.ones(3)))
    cam = renderer.rig.rgb
    h, w = hits.quad.shape
    gx, gy = np.meshgrid(np.arange(w), np.arange(h))
    n = cam.undistort_normalized(np.stack([gx.ravel(), gy.ravel()], 1)).reshape(h, w, 2)
    inside = (np.abs(n[..., 0] * 5 - 0.3) <= 0.5) & (np.abs(n[..., 1] * 5 + 0.2) <= 0.4)
    hit = hits.quad == 0
    # every pixel whose (exact) ray meets the rectangle is a hit, and no other; a ray grazing
    # an edge may go either way (float32 rays)
    margin = (np.abs(np.abs(n[..., 0] * 5 - 0.3) - 0.5) < 1e-4) | (
        np.abs(np.abs(n[..., 1] * 5 + 0.2) - 0.4) < 1e-4
    )
    assert np.array_equal(hit & ~margin, inside & ~margin)
    assert np.allclose(hits.depth[hit], 5.0, atol=1e-4)
    assert np.all(np.isinf(hits.depth[~hit]))
    u_expected = n[..., 0][hit] * 5 - 0.3
    assert np.allclose(hits.u[hit], u_expected, atol=1e-4)


def test_a_near_object_shows_the_parallax_of_the_baseline(renderer: RigRenderer) -> None:
    """A 20 cm square 2.5 m away in front of a wall at 40 m, seen by both cameras."""
    rig = renderer.rig
    z = 2.5
    scene = Scene(
        category="test",
        sky_colour=np.ones(3),
        quads=(_quad((0.1, 0.05, z), 0.1, "car"), _quad((0.0, 0.0, 40.0), 30.0, "facade")),
    )
    th = renderer.cast_thermal(scene)
    ys, xs = np.nonzero(th.quad == 0)
    centroid = np.array([xs.mean(), ys.mean()])
    # where the thermal camera really sees the square (its centre, projected through the rig)
    truth = rig.thermal_stored.project(rig.rgb_to_thermal_frame([[0.1, 0.05, z]]))[0]
    assert np.linalg.norm(centroid - truth) < 0.5  # the centroid of a small square ~ its centre
    # what an infinite-depth mapping of the rgb view would predict instead
    d = rig.R @ np.array([0.1 / z, 0.05 / z, 1.0])
    at_infinity = rig.thermal_stored.project(d[None])[0]
    shift = np.linalg.norm(centroid - at_infinity)
    expected = rig.thermal_stored.K[0, 0] * np.linalg.norm(rig.t[:2]) / z  # f |t| / Z
    assert shift == pytest.approx(expected, rel=0.15)
    assert shift > 2.0


@pytest.mark.parametrize("category", ["urban", "nature", "object"])
def test_scenes_lie_between_2_5_and_50_m_and_fill_the_view(
    renderer: RigRenderer, category: str
) -> None:
    materials = set()
    for i in range(6):
        scene = make_scene(category, np.random.default_rng([9, i]))  # type: ignore[arg-type]
        # shot in landscape: the world's up is the stored image's +x (see Scene.up)
        assert scene.up[0] > 0.99, scene.up
        below_horizon = renderer.rgb_rays @ scene.up < -0.2
        hits = renderer.cast_rgb(scene)
        depth = hits.depth[np.isfinite(hits.depth)]
        assert 2.5 <= depth.min() and depth.max() <= 50.0, (category, i)
        assert not np.any((hits.quad < 0) & below_horizon), "sky seen below the horizon"
        materials |= {scene.quads[q].material for q in np.unique(hits.quad[hits.quad >= 0])}
    expected = {"urban": {"facade", "asphalt", "car"}, "nature": {"vegetation"}, "object": {"car"}}[
        category
    ]
    assert expected <= materials


def test_unknown_category_is_refused() -> None:
    with pytest.raises(ValueError, match="unknown category"):
        make_scene("indoor", np.random.default_rng(0))  # type: ignore[arg-type]
