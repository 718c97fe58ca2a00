"""The task-level policy interface: the task is read once per job, decisions per segment."""

from __future__ import annotations

import io
import json
from pathlib import Path
from typing import ClassVar

import numpy as np
import pytest

from anyuser.errors import ValidationError
from anyuser.pipeline import decode_image, plan
from anyuser.plugins import get_catalog
from anyuser.policy import base
from anyuser.policy.base import Decision, Task, get_policy
from anyuser.wire import parse_camera, parse_sketch

EX = Path(__file__).resolve().parents[2] / "anyuser" / "demos" / "living_room"


class SpyPolicy:
    """Records what it was given."""

    name = "spy"
    begun: ClassVar[list[Task]] = []
    decided: ClassVar[list[int]] = []

    def __init__(self, flavour: str = "plain"):
        self.flavour = flavour

    def begin(self, task: Task):
        SpyPolicy.begun.append(task)
        return self

    def decide(self, segment, context):
        SpyPolicy.decided.append(segment.index)
        return Decision("forward", 0.5, "spy", self.flavour)


@pytest.fixture
def spy(monkeypatch):
    reg = base.Registry("policy")
    reg.add("rules", "anyuser.policy.rules:RulesPolicy")
    reg.add("spy", f"{__name__}:SpyPolicy")
    monkeypatch.setattr(base, "_POLICIES", reg)
    monkeypatch.setattr(base, "_CACHE", {})
    SpyPolicy.begun.clear()
    SpyPolicy.decided.clear()
    return SpyPolicy


def test_the_task_is_read_once_and_each_segment_decided(spy):
    from PIL import Image

    sketch = parse_sketch((EX / "sketch.json").read_text())
    camera = parse_camera((EX / "camera.json").read_text())
    buf = io.BytesIO()
    Image.new("RGB", (640, 480), (10, 20, 30)).save(buf, "PNG")
    p = plan(sketch, grounding=camera, text="not the rug", policy="spy", image=decode_image(buf.getvalue()),
             policy_options={"flavour": "salty"})
    (task,) = spy.begun
    assert task.text == "not the rug" and task.grounding is camera
    assert task.image.shape == (480, 640, 3) and task.image[0, 0].tolist() == [10, 20, 30]
    assert task.vocabulary == get_catalog().action_set("base").tokens == task.actions.tokens
    assert len(task.segmentation.segments) == len(p.decisions) == len(spy.decided)
    assert {d.reason for d in p.decisions} == {"salty"}


def test_policies_are_created_once_per_name_and_options(spy):
    a = get_policy("spy", flavour="x")
    assert get_policy("spy", flavour="x") is a
    assert get_policy("spy", flavour="y") is not a
    assert get_policy("rules") is get_policy("rules")


def test_an_option_the_policy_does_not_take_is_a_structured_error(spy):
    with pytest.raises(ValidationError) as e:
        get_policy("rules", checkpoint="model.pt")
    assert e.value.code == "unknown_option" and e.value.field == "policy_options"


def test_the_rules_policy_keeps_its_decisions_through_the_task_interface():
    sketch = parse_sketch((EX / "sketch.json").read_text())
    camera = parse_camera((EX / "camera.json").read_text())
    p = plan(sketch, grounding=camera)
    rules = get_policy("rules")
    assert [d.macro for d in p.decisions] == [rules.decide(s, base.DecisionContext()).macro
                                              for s in p.segmentation.segments]
    assert json.dumps(p.to_dict())  # the task policy is not part of the plan's record
    assert np.all(np.isfinite([d.confidence for d in p.decisions]))
