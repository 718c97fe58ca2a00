"""A full disk (issue 23): the jobs already accepted still record how they ended, an e-stop
is still latched, new jobs are refused with why and accepted again once there is room. On a
real, small file system (a tmpfs mounted for the test: needs root)."""

from __future__ import annotations

import json

import pytest

from anyuser.errors import ValidationError
from anyuser.service.journal import Journal
from anyuser.testing.disks import NoSmallDisk, fill, small_disk

pytestmark = pytest.mark.e2e


@pytest.fixture
def disk(tmp_path):
    try:
        with small_disk(tmp_path / "disk", 24) as d:
            yield d
    except NoSmallDisk as exc:
        pytest.skip(str(exc))


def test_a_full_disk_lets_accepted_jobs_end_refuses_new_ones_and_recovers(disk):
    j = Journal(disk / "j.sqlite", "r")
    assert (disk / "j.sqlite.reserve").stat().st_size == 8 * 2**20
    payload = json.dumps({"schema": "anyuser.job/1", "pad": "x" * 2000}).encode()
    for k in range(20):
        j.accept(f"a{k}", payload.replace(b"x", str(k % 10).encode(), 1), k)
    fill(disk / "filler")  # something else takes the rest of the disk
    for k in range(20):  # every accepted job still ends, with its result
        j.transition(f"a{k}", "running")
        assert j.finish(f"a{k}", "completed", None, {"done_m": 1.0 * k}, pause_s=0.0) is None
    j.set_state("estop", {"reason": "test"})  # and an e-stop is latched
    with pytest.raises(ValidationError) as e:
        j.accept("new", payload, 0)
    assert e.value.code == "disk_full" and "full" in e.value.message
    assert j.get("new") is None
    assert [j.get(f"a{k}").state for k in range(20)] == ["completed"] * 20
    (disk / "filler").unlink()  # room again: new jobs are taken, the reserve is back
    rec, created = j.accept("new", payload, 0)
    assert created and rec.state == "queued"
    assert (disk / "j.sqlite.reserve").is_file()
    j.close()
    j = Journal(disk / "j.sqlite", "r")  # all of it on the disk
    assert j.get_state("estop") == {"reason": "test"} and j.get("a19").result == {"done_m": 19.0}
    j.close()
