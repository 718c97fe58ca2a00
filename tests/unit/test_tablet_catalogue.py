"""The tablet page's words are all in its catalogue (i18n/en.json): every key the page's
scripts and HTML name is there, and every entry is used, so a translation is complete when it
has en.json's keys."""

from __future__ import annotations

import json
import re
from pathlib import Path

STATIC = Path(__file__).resolve().parents[2] / "anyuser" / "service" / "tablet" / "static"
# keys the page builds from a value: an error's code, a segment's status
DYNAMIC = ("error.", "status.", "study.q.", "study.scale.")


def _catalogue() -> dict[str, str]:
    return json.loads((STATIC / "i18n" / "en.json").read_text())


def _named() -> set[str]:
    keys: set[str] = set()
    for js in STATIC.glob("*.js"):
        code = re.sub(r"//[^\n]*", "", js.read_text())  # (comments name example keys)
        # every string literal shaped like a key ("state.done"): t("…"), a prefix handed on, a choice
        keys |= set(re.findall(r"""["']([a-z]+(?:\.[a-z_]+)+)["']""", code))
        keys |= set(re.findall(r"""\bt\(\s*["'](\w+)["']""", code))
    html = (STATIC / "index.html").read_text()
    keys |= set(re.findall(r'data-i18n(?:-aria|-placeholder|-alt)?="([\w.]+)"', html))
    return keys


def test_every_key_the_page_names_is_in_the_catalogue():
    missing = _named() - set(_catalogue())
    assert not missing, f"not in i18n/en.json: {sorted(missing)}"


def test_every_catalogue_entry_is_used():
    unused = {k for k in _catalogue() if not k.startswith("_") and not k.startswith(DYNAMIC)} - _named()
    assert not unused, f"unused in i18n/en.json: {sorted(unused)}"


def test_every_error_the_page_words_is_one_the_service_can_send():
    """An error entry is for a code some part of AnyUser raises or replies (no dead words)."""
    root = STATIC.parents[3]
    source = "\n".join(p.read_text() for p in (root / "anyuser").rglob("*.py"))
    words = ("error.details", "error.generic")
    for key in (k for k in _catalogue() if k.startswith("error.") and k not in words):
        code = key.removeprefix("error.")
        assert re.search(rf"""["']{code}["']""", source), f"no part of anyuser sends the code {code!r}"


def test_the_html_shows_no_text_of_its_own():
    """Text in index.html outside the catalogue would not be translated."""
    html = (STATIC / "index.html").read_text()
    body = re.sub(r"<script.*?</script>|<!--.*?-->|<head>.*?</head>", "", html, flags=re.S)
    text = re.sub(r"<[^>]+>", " ", body).split()
    assert not text, f"text in index.html outside the catalogue: {text}"
