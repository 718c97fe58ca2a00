"""The study kit off the page: the record's checks, the store, the table's statistics and the
paper's row beside ours, the rating sheet and the ratings it reads back."""

from __future__ import annotations

import base64
import io
import json

import pytest
from PIL import Image

from anyuser.errors import ValidationError
from anyuser.service.tablet.study import PAPER_TASKS, StudyStore, load_tasks
from anyuser.study.report import load_ratings, load_sessions, study_table, write_report
from anyuser.wire.study import parse_study_record


def _png() -> str:
    buf = io.BytesIO()
    Image.new("RGB", (64, 48), (120, 110, 100)).save(buf, "PNG")
    return base64.b64encode(buf.getvalue()).decode()


def _record(**kw):
    rec = {"schema": "anyuser.study/1", "consent": True, "participant": "P01", "group": "elderly",
           "task": "wipe_avoid_cup", "robot": "iiwa", "spec_time_s": 42.0,
           "attempts": {"undo": 1, "clear": 0, "restart": 1, "step_changes": 2, "refused": 0},
           "strokes": [[[5, 5], [40, 30]]], "words": "wipe here", "job_id": "ab12", "job_state": "completed",
           "segments": [{"index": 0, "macro": "forward", "status": "completed", "success": True}],
           "plan_px": [[[5, 5], [40, 30]]], "executed_px": [[5, 6], [39, 30]],
           "answers": {"ease": 4, "confidence": 5, "understood": 4, "satisfaction": 5},
           "photo_b64": _png(), "photo_media": "image/png", "photo_size": [64, 48]}
    rec.update(kw)
    return json.dumps(rec).encode()


def test_nothing_is_recorded_without_consent():
    with pytest.raises(ValidationError) as e:
        parse_study_record(_record(consent=False))
    assert e.value.code == "no_consent" and e.value.field == "consent"


@pytest.mark.parametrize(("kw", "field"), [({"participant": "Jane Doe"}, "participant"),
                                           ({"answers": {"ease": 6}}, "answers.ease"),
                                           ({"email": "x@y"}, "email"),
                                           ({"spec_time_s": -1}, "spec_time_s")])
def test_a_bad_record_is_refused_naming_its_field(kw, field):
    with pytest.raises(ValidationError) as e:
        parse_study_record(_record(**kw))
    assert e.value.field == field, e.value


def test_the_store_keeps_a_line_per_task_and_each_photo_once(tmp_path):
    store = StudyStore(tmp_path, PAPER_TASKS)
    store.add(_record())
    store.add(_record(participant="P02"))
    lines = [json.loads(x) for x in (tmp_path / "sessions.jsonl").read_text().splitlines()]
    assert [r["participant"] for r in lines] == ["P01", "P02"]
    assert "photo_b64" not in lines[0] and lines[0]["photo"] == lines[1]["photo"]
    assert len(list((tmp_path / "photos").iterdir())) == 1
    with pytest.raises(ValidationError) as e:
        store.add(_record(task="fly"))
    assert e.value.code == "unknown_task"
    assert len((tmp_path / "sessions.jsonl").read_text().splitlines()) == 2  # a refusal changes nothing


def test_tasks_from_a_file_or_the_papers_two(tmp_path):
    assert [t.id for t in load_tasks(None)] == ["mop_around_table", "wipe_avoid_cup"]
    f = tmp_path / "t.json"
    f.write_text(json.dumps([{"id": "a", "instruction": "Do a."}, {"id": "a", "instruction": "Again."}]))
    with pytest.raises(ValidationError):
        load_tasks(str(f))


def test_the_table_is_mean_and_sd_per_group_with_the_papers_row(tmp_path):
    store = StudyStore(tmp_path, PAPER_TASKS)
    store.add(_record(spec_time_s=40.0))
    store.add(_record(participant="P02", spec_time_s=60.0, job_state="partial",
                      attempts={"undo": 0, "clear": 0, "restart": 0}, answers={"ease": 2}))
    store.add(_record(participant="C1", group="my pilot"))
    sessions = load_sessions([tmp_path])
    t = study_table(sessions, {sessions[0].key: 5.0, sessions[1].key: 3.0})
    o = t["elderly"]["ours"]
    assert o["participants"] == 2 and o["tasks"] == 2
    assert o["spec_time_s"] == {"mean": 50.0, "sd": pytest.approx(14.14, abs=0.01), "n": 2}
    assert o["attempts"]["mean"] == 2.0  # (1 + 1 undo + 1 restart) and 1
    assert o["ftcr"] == 50.0 and o["efr"]["mean"] == 4.0
    assert o["ease"]["mean"] == 3.0 and o["confidence"]["n"] == 1  # a skipped answer is not a zero
    assert t["elderly"]["paper"]["spec_time_s"] == {"mean": 62.5, "sd": 14.8}
    assert t["my pilot"]["paper"] is None  # a group the paper has not: our row alone


def test_the_report_writes_the_sheet_and_reads_back_the_experts_ratings(tmp_path):
    store = StudyStore(tmp_path / "s", PAPER_TASKS)
    store.add(_record())
    out = tmp_path / "r"
    write_report(load_sessions([tmp_path / "s"]), out)
    sheet = Image.open(out / "sheet" / "0000.png")
    assert sheet.width > 3 * 400  # three panels side by side
    rows = (out / "ratings.csv").read_text().splitlines()
    assert rows[0] == "session,participant,group,task,rating" and len(rows) == 2
    (out / "ratings.csv").write_text(rows[0] + "\n" + rows[1] + "4\n")
    assert list(load_ratings(out / "ratings.csv").values()) == [4.0]
    rep = write_report(load_sessions([tmp_path / "s"]), out, out / "ratings.csv")
    assert rep.groups["elderly"]["ours"]["efr"]["mean"] == 4.0
    assert "4.0 ± 0.0" in (out / "report.md").read_text()
