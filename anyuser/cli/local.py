"""Commands that need no robot on the network: ``version``, ``plugins``, ``segment``,
``validate``, ``plan``, ``schema``, ``prompt``, ``demo``."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from anyuser import __version__
from anyuser.cli._common import EXIT_OK, parse_kv, print_json, read_input
from anyuser.errors import ValidationError


def cmd_version(args: argparse.Namespace) -> int:
    print(f"anyuser {__version__}")
    return EXIT_OK


def cmd_plugins(args: argparse.Namespace) -> int:
    from anyuser.plugins import get_catalog
    from anyuser.specs import EncoderSpec, RobotSpec

    cat = get_catalog()
    rows: list[dict[str, Any]] = []
    for family, reg in (("robot", cat.robots), ("macro", cat.macros), ("encoder", cat.encoders)):
        for name, r in reg.items():
            spec = r.spec
            row: dict[str, Any] = {"family": family, "name": name, "plugin": r.plugin,
                                   "distribution": r.distribution, "version": r.version,
                                   "description": spec.description}
            if isinstance(spec, RobotSpec):
                row.update(platform=spec.platform, work_plane=spec.work_plane,
                           urdf_path=spec.urdf_path, options=dict(spec.options))
            if isinstance(spec, EncoderSpec):
                row.update(kind=spec.kind, output_dim=spec.output_dim)
            rows.append(row)
    if args.json:
        print_json({"plugins": rows})
        return EXIT_OK
    from rich.console import Console
    from rich.table import Table

    table = Table("family", "name", "distribution", "version", "details")
    for row in rows:
        details = f"{row['platform']}, {row['work_plane']}" if row["family"] == "robot" else \
            row["description"]
        if row.get("urdf_path"):
            details += f", urdf {row['urdf_path']}"
        table.add_row(row["family"], row["name"], row["distribution"], row["version"], details)
    Console().print(table)
    return EXIT_OK


def _camera(path: str | None) -> Any:
    if path is None:
        return None
    from anyuser.wire import parse_camera

    return parse_camera(read_input(path, "camera"))


def cmd_segment(args: argparse.Namespace) -> int:
    from anyuser.sketch import SegmentationConfig, segment_sketch
    from anyuser.wire import parse_sketch

    sketch = parse_sketch(read_input(args.sketch, "sketch"))
    cfg = SegmentationConfig(merge_short_m=args.merge_short)
    seg = segment_sketch(sketch, cfg, _camera(args.camera))
    if args.json:
        print_json(seg.to_dict())
        return EXIT_OK
    print(f"{len(seg.segments)} segments, {seg.corners} corners ({seg.length_category}), "
          f"{'metric' if seg.metric else f'pixel proxy L_max {seg.l_max_px:.1f} px'}")
    for s in seg.segments:
        length = f"{s.length_m:.3f} m" if s.length_m is not None else f"{s.length_px:.1f} px"
        kind = "area" if s.is_area else ("closed" if s.is_closed else "path")
        print(f"  [{s.index:>3}] stroke {s.stroke} {kind:<6} {length:>10}  "
              f"dpsi {s.dpsi_deg:+7.1f}°  cut: {s.cut}")
    return EXIT_OK


def cmd_validate(args: argparse.Namespace) -> int:
    from anyuser.wire import parse_job

    job = parse_job(read_input(args.job, "job"))
    print_json({"ok": True, "job_id": job.job_id, "strokes": len(job.sketch.strokes),
                 "points": job.sketch.n_points, "policy": job.policy, "robot": job.robot})
    return EXIT_OK


def cmd_plan(args: argparse.Namespace) -> int:
    from anyuser.pipeline import plan
    from anyuser.viz import plan_overlay
    from anyuser.wire import parse_sketch

    sketch = parse_sketch(read_input(args.sketch, "sketch"))
    image = read_input(args.image, "image") if args.image else None
    grounding = _camera(args.camera)
    if args.plane_points:
        from anyuser.wire import parse_plane_points

        if grounding is not None:
            raise ValidationError("give --camera or --plane-points, not both", code="bad_option",
                                  field="plane_points")
        pts = read_input(args.plane_points, "plane_points")
        grounding = parse_plane_points(pts, sketch.width, sketch.height)
    from anyuser.pipeline import decode_image

    p = plan(sketch, grounding=grounding, text=args.text, policy=args.policy, image=decode_image(image),
             policy_options=parse_kv(args.policy_option, "policy-option"))
    out = Path(args.out)
    plan_overlay(p, image, path=out)
    if args.json:
        print_json({**p.to_dict(), "overlay": str(out)})
        return EXIT_OK
    print(" ".join(p.macros))
    print(f"overlay: {out}")
    return EXIT_OK


def cmd_schema(args: argparse.Namespace) -> int:
    from anyuser.wire import MESSAGES, json_schema

    if args.write:
        d = Path(args.write)
        d.mkdir(parents=True, exist_ok=True)
        for sid in MESSAGES:
            (d / f"{sid.replace('/', '-')}.json").write_text(json.dumps(json_schema(sid),
                                                                        indent=2) + "\n")
        print(f"wrote {len(MESSAGES)} schemas to {d}")
        return EXIT_OK
    if args.name not in MESSAGES:
        raise ValidationError(f"unknown schema {args.name!r}; known: {', '.join(MESSAGES)}",
                              code="unknown_schema", field="name")
    print_json(json_schema(args.name))
    return EXIT_OK


def cmd_prompt(args: argparse.Namespace) -> int:
    from anyuser.policy.prompt import build_prompt

    sys.stdout.write(build_prompt("one_shot" if args.one_shot else "zero_shot"))
    return EXIT_OK


def cmd_demo(args: argparse.Namespace) -> int:
    from rich.console import Console
    from rich.progress import Progress
    from rich.table import Table

    from anyuser.demo import run_demo
    from anyuser.demos import DEFAULT_EXAMPLES

    console = Console()
    examples = tuple(args.example) if args.example else DEFAULT_EXAMPLES
    with Progress(console=console, transient=True) as progress:
        tasks = {name: progress.add_task(f"{Path(name).name}: segments", total=100)
                 for name in examples}

        def on_event(name: str, ev: dict[str, Any]) -> None:
            if ev["type"] == "progress":
                key = next(k for k in tasks if Path(k).name == name)
                progress.update(tasks[key], completed=ev["percent"])

        reports = run_demo(args.out, examples=examples, mode=args.mode, on_event=on_event)
    for rep in reports:
        run = rep.run
        table = Table("seg", "macro", "conf", "status", "adherent", "dev [m]",
                      title=f"{rep.name} on {rep.robot} ({run.params.mode} mode): {run.result.status}")
        table.add_column("detail", overflow="fold")  # wrapped, never cut: it says why
        for o in run.result.segments:
            table.add_row(str(o.index), o.macro, f"{o.confidence:.2f}", o.status,
                          "yes" if o.adherent else "no",
                          "-" if o.max_deviation_m is None else f"{o.max_deviation_m:.3f}",
                          o.detail)
        console.print(table)
        console.print(f"success {100 * run.result.success_rate:.0f}%, adherence "
                      f"{100 * run.result.adherence_rate:.0f}% (band {run.params.adherence_band_m} m), "
                      f"wall time {rep.elapsed_s:.1f} s")
        for name, path in rep.files.items():
            console.print(f"  {name}: {path}")
    if args.example:  # the learned policy's plan beside the rules' belongs to the default run only
        return EXIT_OK
    from anyuser.demo import learned_plan

    lp = learned_plan(Path(args.out) / "learned")
    if lp is None:
        console.print("learned policy: no shipped checkpoint (make model INSTALL=1)")
    elif "skipped" in lp:
        console.print(f"learned policy: {lp['skipped']}")
    else:
        constraint = (lp["constraint"] or {}).get("class", "-")
        console.print(f"{lp['example']} planned by the learned policy: {' '.join(lp['learned'])}\n"
                      f"  (rules policy: {' '.join(lp['rules'])}); constraint {constraint}; "
                      f"overlay: {lp['overlay']}")
    return EXIT_OK


def add_local_commands(sub: Any) -> None:
    """Add the local subcommands to the main parser's subparsers."""
    sub.add_parser("version", help="print the version").set_defaults(func=cmd_version)

    s = sub.add_parser("plugins", help="list registered robots, macros and encoders")
    s.add_argument("--json", action="store_true")
    s.set_defaults(func=cmd_plugins)

    s = sub.add_parser("segment", help="segment a sketch file into atomic segments")
    s.add_argument("sketch", help="anyuser.sketch/1 JSON file, or - for stdin")
    s.add_argument("--camera", help="anyuser.camera/1 JSON: metric lengths and grounding")
    s.add_argument("--merge-short", type=float, default=None, metavar="M",
                   help="merge segments shorter than M metres (paper: 0.20)")
    s.add_argument("--json", action="store_true")
    s.set_defaults(func=cmd_segment)

    s = sub.add_parser("validate", help="validate an anyuser.job/1 file (exit 2 if invalid)")
    s.add_argument("job", help="job JSON file, or - for stdin")
    s.set_defaults(func=cmd_validate)

    s = sub.add_parser("plan", help="choose one macro per segment and draw the plan overlay")
    s.add_argument("--sketch", required=True)
    s.add_argument("--image", help="the photo the sketch was drawn on (PNG/JPEG)")
    s.add_argument("--camera", help="camera model JSON of the photo")
    s.add_argument("--plane-points", metavar="FILE",
                   help="instead of --camera: 4+ points of the photo with their plane coordinates, "
                        'JSON [{"px": [u, v], "plane": [x, y]}, ...]')
    s.add_argument("--text", help="optional language cue")
    s.add_argument("--policy", default="rules", help="rules, or learned (the AnyUser network)")
    s.add_argument("--policy-option", action="append", metavar="KEY=VALUE",
                   help="policy option, e.g. checkpoint=FILE, device=cuda")
    s.add_argument("--out", default="plan.png", help="overlay PNG to write (default plan.png)")
    s.add_argument("--json", action="store_true")
    s.set_defaults(func=cmd_plan)

    s = sub.add_parser("schema", help="print a message's JSON Schema, or write them all")
    s.add_argument("name", nargs="?", default="anyuser.job/1")
    s.add_argument("--write", metavar="DIR", help="write every schema into DIR")
    s.set_defaults(func=cmd_schema)

    s = sub.add_parser("prompt", help="print the default prompt L_0 (the decision rules)")
    s.add_argument("--one-shot", action="store_true", help="the variant with a worked example")
    s.set_defaults(func=cmd_prompt)

    from anyuser.demos import DEFAULT_EXAMPLES, example_names

    s = sub.add_parser("demo", help="run example jobs end to end (SAPIEN robots, or the kinematic one) "
                                    "and write overlays, plots, recordings and results")
    s.add_argument("--out", default="anyuser-demo", help="output folder (one subfolder per example)")
    s.add_argument("--example", action="append",
                   help=f"a shipped example ({', '.join(example_names())}) or a folder with a "
                        f"scene.json (repeatable; default: {', '.join(DEFAULT_EXAMPLES)})")
    s.add_argument("--mode", choices=["paper", "closed_loop"], default="paper")
    s.set_defaults(func=cmd_demo)
