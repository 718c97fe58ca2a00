"""Hypothesis strategies for structure-aware fuzzing of the wire: messages shaped like AnyUser's
(the right keys, plausible and wrong values), any JSON, and byte flips of valid messages. For
property tests and for ``bench/chaos.py``'s fuzz line."""

from __future__ import annotations

import json
from typing import Any

from hypothesis import strategies as st

WORDS = ["schema", "sketch", "strokes", "job_id", "params", "camera", "command", "image", "text",
         "snapshot", "plane_points", "policy", "width", "height", "anyuser.job/1", "id", "data_b64"]
SCHEMAS = ["anyuser.job/1", "anyuser.control/1", "anyuser.register/1", "anyuser.job/2", "", "x"]

numbers = st.one_of(st.integers(-2**70, 2**70), st.floats(allow_nan=False, allow_infinity=False),
                    st.sampled_from([0, -1, 1e308, -0.0, 2**63, 0.5]))
texts = st.one_of(st.text(max_size=24), st.sampled_from(WORDS),
                  st.sampled_from(["*", "a/b", "x\n", "../..", "$", "?", "#", "%00", "🤖" * 3]))
scalars = st.one_of(st.none(), st.booleans(), numbers, texts)
any_json = st.recursive(scalars, lambda inner: st.one_of(
    st.lists(inner, max_size=6), st.dictionaries(st.one_of(st.sampled_from(WORDS), st.text(max_size=8)),
                                                  inner, max_size=6)), max_leaves=24)


def _maybe(strategy: st.SearchStrategy) -> st.SearchStrategy:
    """The plausible value, or anything at all in its place."""
    return st.one_of(strategy, strategy, strategy, any_json)


points = st.lists(st.lists(_maybe(numbers), min_size=0, max_size=3), max_size=12)
sketches = st.fixed_dictionaries(
    {"width": _maybe(st.integers(-10, 5000)), "height": _maybe(st.integers(-10, 5000)),
     "strokes": _maybe(st.lists(_maybe(points), max_size=4))},
    optional={"schema": _maybe(st.sampled_from(["anyuser.sketch/1", "x"])), "labels": any_json})
cameras = st.fixed_dictionaries(
    {k: _maybe(numbers) for k in ("width", "height", "fx", "fy", "cx", "cy")}
    | {"T_world_camera": _maybe(st.lists(st.lists(_maybe(numbers), min_size=4, max_size=4),
                                         min_size=4, max_size=4))},
    optional={"plane_z_m": _maybe(numbers), "name": texts, "schema": texts})
jobs = st.fixed_dictionaries(
    {"schema": st.sampled_from(SCHEMAS), "sketch": _maybe(sketches)},
    optional={"camera": _maybe(cameras), "job_id": texts, "text": _maybe(st.text(max_size=200)),
              "params": _maybe(st.dictionaries(st.sampled_from(["d_safety_m", "h_clearance_m", "perception",
                                                                "d_step_m", "speed"]), scalars)),
              "policy": _maybe(st.sampled_from(["rules", "learned", "x"])), "owner": texts,
              "snapshot": _maybe(st.fixed_dictionaries({"camera": texts, "id": texts})),
              "image": _maybe(st.fixed_dictionaries({"data_b64": texts, "media_type": texts})),
              "plane_points": any_json, "policy_options": any_json, "macro_overrides": any_json,
              "robot": texts})
controls = st.fixed_dictionaries(
    {"schema": st.sampled_from(SCHEMAS), "command": _maybe(st.sampled_from(["cancel", "estop", "resume",
                                                                             "halt", ""]))},
    optional={"job_id": texts})
registers = st.fixed_dictionaries(
    {"schema": st.sampled_from(SCHEMAS),
     "image": _maybe(st.fixed_dictionaries({"data_b64": texts, "media_type": texts})),
     "snapshot": _maybe(st.fixed_dictionaries({"camera": texts, "id": texts}))},
    optional={"points": any_json})
messages = st.one_of(jobs, controls, registers, any_json)


def encoded(strategy: st.SearchStrategy) -> st.SearchStrategy:
    """JSON bytes of what ``strategy`` draws (numbers beyond JSON's written as they come)."""
    return strategy.map(lambda obj: json.dumps(obj, allow_nan=False).encode())


@st.composite
def flipped(draw: Any, valid: list[bytes]) -> bytes:
    """One of ``valid`` with a few bytes changed, cut short, or grown."""
    b = bytearray(draw(st.sampled_from(valid)))
    for _ in range(draw(st.integers(1, 8))):
        op = draw(st.integers(0, 3))
        i = draw(st.integers(0, max(0, len(b) - 1)))
        if op == 0 and b:
            b[i] = draw(st.integers(0, 255))
        elif op == 1:
            del b[i:]
        elif op == 2:
            b[i:i] = draw(st.binary(max_size=8))
        elif b:
            del b[i]
    return bytes(b)


def payloads(valid: list[bytes]) -> st.SearchStrategy:
    """What a fuzzer sends a key: a message shaped like ours, any JSON, or a valid one damaged."""
    return st.one_of(encoded(messages), flipped(valid), st.binary(max_size=64))


def draw_many(strategy: st.SearchStrategy, n: int, seed: int = 0) -> list[Any]:
    """``n`` draws of ``strategy`` (deterministic for a seed), outside a test."""
    from hypothesis import HealthCheck, Phase, given, settings
    from hypothesis import seed as fixed_seed

    out: list[Any] = []

    @fixed_seed(seed)
    @settings(max_examples=n, database=None, deadline=None, suppress_health_check=list(HealthCheck),
              phases=[Phase.generate])
    @given(strategy)
    def collect(x: Any) -> None:
        out.append(x)

    collect()
    return out
