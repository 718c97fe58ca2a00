"""Requests served on the robot thread: a cheap one (the state) inside a control tick, a photo
only between primitives."""

import threading

from anyuser.service.calls import RobotCalls


def test_a_state_request_is_answered_within_a_tick_and_a_photo_waits_for_the_primitive():
    calls = RobotCalls(threading.Condition())
    state = calls.call(lambda: "state", per_tick=True)
    photo = calls.call(lambda: "photo")
    calls.serve_tick()  # what a control tick of a motion runs
    assert state.result(timeout=0) == "state"
    assert not photo.done()  # a render mid-motion would stall the control loop
    assert calls  # still waiting
    calls.serve()  # between primitives: everything
    assert photo.result(timeout=0) == "photo"
    assert not calls


def test_a_failing_call_fails_its_future_and_stopping_fails_every_waiting_call():
    calls = RobotCalls(threading.Condition())
    bad = calls.call(lambda: 1 / 0, per_tick=True)
    calls.serve_tick()
    assert isinstance(bad.exception(timeout=0), ZeroDivisionError)
    waiting = [calls.call(lambda: 1), calls.call(lambda: 2, per_tick=True)]
    calls.fail_all()
    assert all(f.exception(timeout=0).code == "stopping" for f in waiting)
