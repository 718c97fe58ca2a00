"""``anyuser study``: the user-study kit's report (the tablet records: ``anyuser tablet --study``)."""

from __future__ import annotations

import argparse
from typing import Any

from anyuser.cli._common import print_json


def cmd_study_report(args: argparse.Namespace) -> int:
    from anyuser.study.report import load_sessions, table_markdown, write_report

    rep = write_report(load_sessions(args.sessions), args.out, args.ratings)
    if args.json:
        print_json(rep.to_dict())
    else:
        print(table_markdown(rep.groups))
        print(f"\n{rep.n_sessions} tasks; " + ", ".join(str(f) for f in rep.files))
    return 0


def add_study_commands(sub: Any) -> None:
    """Add ``study`` and its subcommands."""
    s = sub.add_parser("study", help="the user-study kit: report on the sessions the tablet recorded")
    ssub = s.add_subparsers(dest="study_command", required=True)
    r = ssub.add_parser("report", help="the paper's user-study table for our sessions, and the expert's "
                                       "rating sheet")
    r.add_argument("sessions", nargs="+",
                   help="sessions.jsonl files, or study folders (anyuser tablet --study)")
    r.add_argument("--out", required=True, help="folder for report.md/json, rating_sheet.html, ratings.csv")
    r.add_argument("--ratings", help="the rating sheet's ratings.csv, filled in: the EFR column")
    r.add_argument("--json", action="store_true", help="the table as JSON")
    r.set_defaults(func=cmd_study_report)
