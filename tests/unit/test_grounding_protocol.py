"""A grounding is a protocol (anyuser.grounding.Grounding): the camera model and the plane
homography meet it, and so does any other way of putting pixels on the plane, which the
segmenter then uses as it uses theirs."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from anyuser.grounding import CameraModel, Grounding, PlaneHomography
from anyuser.sketch import Sketch, segment_sketch


@dataclass(frozen=True)
class Scaled:
    """A photo taken square-on: 1 px = 1 cm, y up the page is +y on the plane."""

    width: int = 640
    height: int = 480
    plane_z_m: float = 0.0
    name: str = "square-on"

    def pixel_to_plane(self, uv, *, field_name="points"):
        uv = np.asarray(uv, float).reshape(-1, 2)
        return np.column_stack([uv[:, 0] * 0.01, (self.height - uv[:, 1]) * 0.01])

    def plane_to_pixel(self, xy):
        xy = np.asarray(xy, float).reshape(-1, 2)
        return np.column_stack([xy[:, 0] / 0.01, self.height - xy[:, 1] / 0.01])

    def jacobian_plane_from_pixel(self, uv):
        n = len(np.asarray(uv, float).reshape(-1, 2))
        return np.repeat(np.array([[[0.01, 0.0], [0.0, -0.01]]]), n, axis=0)

    def local_scale_m_per_px(self, uv):
        return np.full(len(np.asarray(uv, float).reshape(-1, 2)), 0.01)


def test_the_groundings_meet_the_protocol_and_so_does_ones_own():
    cam = CameraModel.look_at((2.0, 2.0, 3.0), (2.0, 2.0, 0.0), width=640, height=480, hfov_deg=70.0)
    hom = PlaneHomography.from_pairs(640, 480, [((0, 0), (0, 0)), ((640, 0), (6.4, 0)),
                                                ((640, 480), (6.4, -4.8)), ((0, 480), (0, -4.8))])
    for g in (cam, hom, Scaled()):
        assert isinstance(g, Grounding)
    assert not isinstance(object(), Grounding)


def test_the_segmenter_measures_through_any_grounding():
    line = np.column_stack([np.linspace(100, 400, 61), np.full(61, 240.0)])  # 300 px: 3 m on the plane
    seg = segment_sketch(Sketch(640, 480, (line,)), grounding=Scaled())
    assert seg.metric
    assert sum(s.length_m for s in seg.segments) == pytest.approx(3.0, abs=0.02)
    assert seg.segments[0].ground[0] == pytest.approx([1.0, 2.4], abs=0.02)


def test_the_old_name_camera_is_accepted_for_one_release_with_a_warning():
    # (issue 24) parameters named `camera` held any grounding; they are `grounding` now, and the
    # old keyword still works, with a DeprecationWarning, until 0.3
    from anyuser.pipeline import plan
    from anyuser.policy.base import Task

    sk = Sketch.from_points(640, 480, [[(100, 300), (400, 300)]])
    g = Scaled()
    new = plan(sk, grounding=g)
    with pytest.warns(DeprecationWarning, match="grounding="):
        old = plan(sk, camera=g)
    assert [s.length_m for s in old.segmentation.segments] == [s.length_m for s in new.segmentation.segments]
    with pytest.warns(DeprecationWarning):
        assert segment_sketch(sk, camera=g).to_dict() == segment_sketch(sk, None, g).to_dict()
    with pytest.raises(TypeError, match="both"), pytest.warns(DeprecationWarning):
        plan(sk, grounding=g, camera=g)
    task = Task(new.segmentation, grounding=g)
    with pytest.warns(DeprecationWarning, match="Task.grounding"):
        assert task.camera is g
