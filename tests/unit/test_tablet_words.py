"""What the tablet says of a segment's outcome (static/words.js, run in node with the catalogue)."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import pytest

STATIC = Path(__file__).resolve().parents[2] / "anyuser" / "service" / "tablet" / "static"

SCRIPT = """
import { readFileSync } from "node:fs";
globalThis.navigator = { language: "en" };
globalThis.document = { documentElement: {} };
globalThis.fetch = async (url) => ({
  ok: true, json: async () => JSON.parse(readFileSync(new URL(url, STATIC))) });
const { loadCatalogue } = await import(new URL("i18n.js", STATIC));
const { outcomeWords } = await import(new URL("words.js", STATIC));
await loadCatalogue();
console.log(JSON.stringify(RECORDS.map(outcomeWords)));
"""


def _words(records: list[dict]) -> list[dict]:
    if shutil.which("node") is None:
        pytest.skip("no node here")
    code = (f"const STATIC = {json.dumps(STATIC.as_uri() + '/')};\n"
            f"const RECORDS = {json.dumps(records)};\n" + SCRIPT)
    out = subprocess.run(["node", "--input-type=module", "-e", code], capture_output=True, text=True,
                         timeout=60)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout)


def test_a_failed_segment_says_why_in_the_robots_words_and_a_refused_one_in_the_catalogues():
    why = "the path runs back under the base, which cannot back up onto it"
    failed, bare, refused = _words([
        {"status": "failed", "detail": why, "success": False},
        {"status": "failed", "detail": "", "success": False},
        {"status": "refused", "detail": "workspace: outside the room", "success": False}])
    assert not failed["done"] and why in failed["text"]
    assert "it failed" in bare["text"]  # nothing more to say
    assert "safety limits" in refused["text"] and "outside the room" not in refused["text"]
