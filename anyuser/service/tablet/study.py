"""The tablet's user-study mode (``anyuser tablet --study DIR``): the page records a task only
with the participant's consent switched on, and the records land here, on the experimenter's
machine, as JSON Lines (``DIR/sessions.jsonl``; photos once each under ``DIR/photos/``)."""

from __future__ import annotations

import base64
import hashlib
import json
import os
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import msgspec

from anyuser.errors import ValidationError
from anyuser.wire.study import QUESTIONS, parse_study_record

SESSIONS = "sessions.jsonl"


@dataclass(frozen=True)
class StudyTask:
    """A task shown to participants: its id, the words shown, and the robot it is for (a robot
    type or id; the page preselects a robot whose id or type matches)."""

    id: str
    instruction: str
    robot: str | None = None


# The paper's two study tasks (section VI-C).
PAPER_TASKS = (
    StudyTask("mop_around_table", "Mop the area around the table.", "realman_aidal"),
    StudyTask("wipe_avoid_cup", "Wipe this section of the table, avoiding the cup.", "kuka_iiwa"),
)


def load_tasks(path: str | None) -> tuple[StudyTask, ...]:
    """The tasks of a study: a JSON list of ``{id, instruction, robot?}``, or the paper's two.

    Raises:
        ValidationError: The file is not such a list (``study_tasks``).
    """
    if path is None:
        return PAPER_TASKS
    try:
        raw = json.loads(Path(path).read_text())
        tasks = tuple(StudyTask(str(t["id"]), str(t["instruction"]), t.get("robot")) for t in raw)
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise ValidationError(f"{path}: not a list of study tasks {{id, instruction, robot?}}: {exc}",
                              code="invalid_value", field="study_tasks") from None
    if not tasks or len({t.id for t in tasks}) != len(tasks):
        raise ValidationError(f"{path}: the tasks need distinct ids, and one at least", code="invalid_value",
                              field="study_tasks")
    return tasks


class StudyStore:
    """Appends consented study records to ``DIR/sessions.jsonl``.

    Args:
        root: The study's directory (made if missing).
        tasks: The tasks the page offers.
    """

    def __init__(self, root: str | Path, tasks: tuple[StudyTask, ...] = PAPER_TASKS):
        self.root = Path(root)
        (self.root / "photos").mkdir(parents=True, exist_ok=True)
        self.tasks = tasks
        self._lock = threading.Lock()

    def describe(self) -> dict[str, Any]:
        """What the page needs to run the study: the tasks and the questions."""
        return {"enabled": True, "tasks": [t.__dict__ for t in self.tasks], "questions": list(QUESTIONS)}

    def add(self, raw: bytes | dict[str, Any]) -> dict[str, Any]:
        """Check and keep one record; its photo goes to ``photos/<sha256>.png`` (or .jpg) once.

        Raises:
            ValidationError: Not an ``anyuser.study/1`` record, no consent, or an unknown task.
        """
        rec = parse_study_record(raw)
        if rec.task not in {t.id for t in self.tasks}:
            raise ValidationError(f"no study task {rec.task!r} (this study has "
                                  f"{', '.join(t.id for t in self.tasks)})", code="unknown_task",
                                  field="task")
        out = msgspec.to_builtins(rec)
        out["t_ms"] = int(time.time() * 1000)
        if (b64 := out.pop("photo_b64", None)) is not None:
            try:
                image = base64.b64decode(b64, validate=True)
            except ValueError:
                raise ValidationError("photo_b64 is not base64", code="image_invalid",
                                      field="photo_b64") from None
            ext = "png" if out["photo_media"] == "image/png" else "jpg"
            name = f"photos/{hashlib.sha256(image).hexdigest()[:24]}.{ext}"
            if not (self.root / name).exists():
                (self.root / name).write_bytes(image)
            out["photo"] = name
        line = json.dumps(out, separators=(",", ":")) + "\n"
        with self._lock, (self.root / SESSIONS).open("a") as f:
            f.write(line)
            f.flush()
            os.fsync(f.fileno())  # an answered questionnaire is not lost to a power cut
        return {"ok": True, "participant": rec.participant, "task": rec.task}


def study_routes(store: StudyStore | None, api: Any) -> list[Any]:
    """The study's two routes: GET ``/api/study`` (off without ``--study``), POST
    ``/api/study/sessions``."""
    from starlette.responses import JSONResponse
    from starlette.routing import Route

    def describe(p: dict, _: Any, who: dict) -> Any:
        return JSONResponse(store.describe() if store else {"enabled": False})

    def add(p: dict, body: Any, who: dict) -> Any:
        if store is None:
            raise ValidationError("this tablet runs no study (anyuser tablet --study DIR)", code="no_study",
                                  field=None)
        if not isinstance(body, dict):
            raise ValidationError("a study record is a JSON object", code="invalid_value", field="$")
        return JSONResponse(store.add(body))  # (the body is decoded once, by the endpoint)

    return [Route("/api/study", api(describe), methods=["GET"]),
            Route("/api/study/sessions", api(add), methods=["POST"])]
