"""The path segments the segmenter builds field by field (anyuser.sketch.segment._path_segments
sets a Segment's fields at once, bypassing the frozen dataclass's __init__ for speed) are the
objects Segment(...) would build: every field set, nothing else, equal and still frozen."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from anyuser.sketch import Segment, Sketch, segment_sketch
from tests.conftest import densify


def _sketch() -> Sketch:
    zigzag = densify([(50, 50), (700, 60), (80, 300), (720, 500)])
    shaft = densify([(100, 550), (600, 550)])
    caret = densify([(570, 530), (600, 550), (570, 570)])
    t = [np.arange(len(p), dtype=float) * 8.0 for p in (zigzag, shaft, caret)]
    return Sketch.from_points(800, 600, [zigzag, shaft, caret], t_ms=t)


def test_path_segments_are_what_their_constructor_builds():
    r = segment_sketch(_sketch())
    paths = [s for s in r.segments if s.is_path]
    assert len(paths) >= 3
    names = [f.name for f in dataclasses.fields(Segment)]
    # _path_segments builds them without __init__: nothing __init__ would run may be there
    assert not hasattr(Segment, "__post_init__") and not hasattr(Segment, "__slots__")
    assert all(f.default_factory is dataclasses.MISSING for f in dataclasses.fields(Segment))
    for s in paths:
        assert sorted(vars(s)) == sorted(names)  # every field, and nothing else
        built = Segment(**{n: getattr(s, n) for n in names})
        assert built == s
        assert type(s) is Segment
        with pytest.raises(dataclasses.FrozenInstanceError):
            s.index = 99  # type: ignore[misc]
        assert s.normalized.shape == s.polyline.shape  # its cached property works as on any
