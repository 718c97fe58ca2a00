"""The networked commands of the CLI: ``serve``, ``robots``, ``submit``, ``register``, ``jobs``,
``cancel``, ``estop``, ``resume``. Thin: parse, call :class:`anyuser.service.worker.Worker` or
:class:`anyuser.service.client.Client`, render."""

from __future__ import annotations

import argparse
import json
import signal
import sys
from typing import Any

from anyuser.cli._common import parse_kv, print_json, read_input, state_dir
from anyuser.errors import AnyuserError, ValidationError


def _client(args: argparse.Namespace) -> Any:
    from anyuser.service.client import Client

    return Client(args.connect, args.zenoh_config, timeout_s=args.timeout)


SERVE_SWITCH_INTERVAL_S = 0.001


def cmd_serve(args: argparse.Namespace) -> int:
    from anyuser.service.worker import Worker, WorkerConfig, wait_forever

    options = parse_kv(args.option, "option")
    if args.scene is not None:
        options["category"] = args.scene
    if args.seed is not None:
        options["seed"] = args.seed
    rid = args.id or args.robot
    cfg = WorkerConfig(args.robot, rid, options, args.journal or state_dir() / f"{rid}.sqlite",
                       args.queue, tuple(args.listen or ()), tuple(args.connect or ()), args.zenoh_config,
                       args.record, parse_kv(args.policy_option, "policy-option"), args.journal_recover,
                       args.journal_keep or None, args.journal_keep_days or None,
                       int(args.journal_max_mb * 2**20) if args.journal_max_mb else None,
                       args.deadman_s or None)
    if "checkpoint" in cfg.policy_options:
        # a checkpoint that cannot load would fail every learned job: refused here, at start
        from anyuser.policy.base import get_policy

        get_policy("learned", **cfg.policy_options)
    # this process serves one robot: a thread that waits on Zenoh or the disk (an ack, a STOP)
    # gets the GIL back from a robot thread that computes within 1 ms, not Python's 5 ms
    sys.setswitchinterval(SERVE_SWITCH_INTERVAL_S)
    worker = Worker(cfg)
    if worker.journal.moved_aside:
        print(f"the journal was corrupt: moved to {worker.journal.moved_aside}; a new one started",
              file=sys.stderr, flush=True)
    if worker.estopped:
        held = worker.estop_log[-1] if worker.estop_log else {}
        why = held.get("reason") or "held from before the restart"
        print(f"robot {rid!r} is e-stopped ({why}): an operator must resume it",
              file=sys.stderr, flush=True)
    worker.start()
    print(f"serving robot {rid!r} ({args.robot}); journal {cfg.journal_path}; Ctrl-C to stop", flush=True)

    def _stop(*_: Any) -> None:
        worker.request_stop()

    signal.signal(signal.SIGTERM, _stop)
    signal.signal(signal.SIGINT, _stop)
    try:
        wait_forever(worker)
    finally:
        worker.stop()
    return 0


def cmd_robots(args: argparse.Namespace) -> int:
    with _client(args) as c:
        rows = []
        for rid in c.robots():
            try:
                rows.append({"robot_id": rid, **c.state(rid)})
            except Exception as exc:  # listed but not answering: say so
                rows.append({"robot_id": rid, "error": str(exc)})
    if args.json:
        print_json(rows)
        return 0
    if not rows:
        print("no robots are serving (start one: anyuser serve --robot kinematic)")
    for r in rows:
        if "error" in r:
            print(f"{r['robot_id']}: {r['error']}")
            continue
        state = "E-STOPPED" if r["estopped"] else ("busy " + r["current_job"] if r["current_job"] else "idle")
        print(f"{r['robot_id']}: {r['robot']} ({r['platform']}, {r['work_plane']}), {state}, "
              f"{len(r['queue'])}/{r['queue_max']} waiting, cameras: {', '.join(r['cameras']) or '-'}")
    return 0


def cmd_submit(args: argparse.Namespace) -> int:
    from anyuser.wire import parse_camera

    raw = read_input(args.sketch, "sketch")
    try:
        sketch = json.loads(raw)
    except ValueError as exc:
        raise ValidationError(f"{args.sketch} is not JSON: {exc}", code="invalid_json",
                              field="sketch") from None
    parts: dict[str, Any] = {"sketch": sketch, "text": args.text, "job_id": args.job_id,
                             "params": parse_kv(args.param, "param") or None, "policy": args.policy,
                             "policy_options": parse_kv(args.policy_option, "policy-option") or None}
    if args.register_to and not args.image:
        raise ValidationError("--register-to registers --image: give the photo", code="missing_field",
                              field="image")
    if args.register_to and (args.camera or args.plane_points):
        raise ValidationError("--register-to grounds --image by the robot's photo: give no --camera or "
                              "--plane-points with it", code="invalid_value", field="register_to")
    with _client(args) as c:
        if args.snapshot:
            parts["snapshot"] = c.photo(args.robot, args.snapshot)
        else:
            parts["image_png"] = read_input(args.image, "image")
        if args.register_to:  # your own photo, grounded through a fresh robot photo
            parts["snapshot"] = c.photo(args.robot, args.register_to)
            reg = c.register(args.robot, parts["image_png"], parts["snapshot"])
            if not args.json:
                q = reg["quality"]
                print(f"registered to {args.register_to} photo {reg['snapshot_id']}: {q['inliers']} inliers, "
                      f"{q['rms_px']} px rms ({q.get('rms_m', 0) * 100:.1f} cm on the plane)")
        elif not args.snapshot:
            if args.camera:
                parts["camera"] = parse_camera(read_input(args.camera, "camera"))
            if args.plane_points:
                parts["plane_points"] = json.loads(read_input(args.plane_points, "plane_points"))
        ack = c.submit(args.robot, **parts)
        if not args.wait:
            print_json(ack) if args.json else print(f"accepted job {ack['job_id']} "
                                                     f"(queue position {ack['queue_position']})")
            return 0
        rec = _watch(c, args.robot, ack["job_id"], quiet=args.json, timeout_s=args.wait_timeout)
    if args.json:
        print_json(rec)
    return 0 if rec and rec["state"] in ("completed",) else 1


def cmd_register(args: argparse.Namespace) -> int:
    from anyuser.viz.plots import registration_overlay

    image = read_input(args.image, "image")
    with _client(args) as c:
        photo = c.photo(args.robot, args.camera_name)
        reg = c.register(args.robot, image, photo)
    if args.overlay:
        registration_overlay(image, reg, path=args.overlay)
    if args.json:
        print_json(reg)
        return 0
    q = reg["quality"]
    print(f"registered to {photo.camera_name} photo {reg['snapshot_id']}: {q['inliers']} inliers of "
          f"{q['matches']} matches, {q['rms_px']} px rms ({q.get('rms_m', 0) * 100:.1f} cm on the plane), "
          f"spread {q['spread']:.0%} of the photo")
    print(f"submit with: anyuser submit --robot {args.robot} --image {args.image} --register-to "
          f"{photo.camera_name} --sketch SKETCH.json")
    if args.overlay:
        print(f"wrote {args.overlay}")
    return 0


def _watch(c: Any, robot: str, job_id: str, *, quiet: bool, timeout_s: float) -> dict[str, Any]:
    from rich.console import Console
    from rich.progress import Progress

    console = Console(stderr=quiet)
    with Progress(console=console, transient=True, disable=quiet) as progress:
        task = progress.add_task(f"job {job_id}", total=100)
        for ev in c.events(robot, job_id, timeout_s=timeout_s, after_seq=-1):
            kind, d = ev["type"], ev.get("data", {})
            if kind == "progress":
                progress.update(task, completed=d.get("percent", 0))
            elif kind == "segment_started" and not quiet:
                progress.update(task, description=f"segment {d.get('index')}: {d.get('macro')} "
                                                  f"({d.get('confidence', 0):.2f})")
            elif kind == "check_under" and not quiet:
                console.print(f"check_under: clearance {d.get('clearance_m')} m, traversable "
                              f"{d.get('traversable')}")
    rec = c.wait(robot, job_id, timeout_s=timeout_s)
    if rec is None:
        raise AnyuserError(f"robot {robot!r} has no job {job_id!r} in its journal", code="unknown_job",
                           field="job_id")
    if not quiet:
        res = rec.get("result") or {}
        console.print(f"job {job_id}: {rec['state']}" + (f" ({rec['reason']})" if rec.get("reason") else ""))
        for s in res.get("segments", []):
            console.print(f"  {s['index']:>2} {s['macro']:<12} {s['status']:<16} "
                          f"{'adherent' if s['adherent'] else 'off-band'} {s.get('detail', '')}")  # wrapped
    return rec


def cmd_jobs(args: argparse.Namespace) -> int:
    with _client(args) as c:
        jobs = c.jobs(args.robot, args.job)
    if args.json:
        print_json(jobs)
        return 0
    for j in jobs:
        print(f"{j['job_id']}: {j['state']}" + (f" ({j['reason']})" if j.get("reason") else ""))
    return 0


def cmd_control(args: argparse.Namespace) -> int:
    with _client(args) as c:
        reply = c.control(args.robot, args.command, getattr(args, "job", None))
    if args.json:
        print_json(reply)
    else:
        print(f"{args.command}: {'done' if reply['ok'] else 'nothing to do'} - {reply['detail']}")
    return 0 if reply["ok"] else 1


def _raise_interrupt(*_: Any) -> None:
    raise KeyboardInterrupt


def cmd_tablet(args: argparse.Namespace) -> int:
    from anyuser.service.tablet import TabletServer
    from anyuser.service.tablet.study import StudyStore, load_tasks

    study = StudyStore(args.study, load_tasks(args.study_tasks)) if args.study else None
    with _client(args) as c:
        server = TabletServer(c, args.host, args.port, token=args.token,
                              allow_hosts=tuple(args.allow_host or ()), operator_token=args.operator_token,
                              tls_cert=args.tls_cert, tls_key=args.tls_key, study=study)
        print(f"tablet page: {server.url} (robots via Zenoh); Ctrl-C to stop", flush=True)
        if study:
            print(f"user study: consented tasks are recorded in {study.root}/sessions.jsonl "
                  "(anyuser study report)", flush=True)
        if server.operator_url:
            print(f"operator page: {server.operator_url} (cancel any job, resume after an e-stop)",
                  flush=True)
        if server.token and not args.token:
            print("open the page with its token (in the URL above): API calls without it are refused",
                  flush=True)
        if server.token and not server.tls:
            print("warning: beyond loopback without --tls-cert/--tls-key the token and the sketches "
                  "travel in clear text", file=sys.stderr, flush=True)
        try:
            server.serve_forever()  # uvicorn handles Ctrl-C and SIGTERM: it returns
        except KeyboardInterrupt:
            pass
        finally:
            server.stop()
    return 0


def cmd_router(args: argparse.Namespace) -> int:
    """A Zenoh router (a session in router mode is a full router): one per host of a fleet."""
    import time

    import zenoh

    from anyuser.service.transport import make_config

    cfg = make_config(mode="router", listen=args.listen or (), config_file=args.zenoh_config)
    cfg.insert_json5("mode", '"router"')
    session = zenoh.open(cfg)
    print(f"zenoh router {session.info.zid()} running; Ctrl-C to stop", flush=True)
    signal.signal(signal.SIGTERM, _raise_interrupt)
    try:
        while True:
            time.sleep(1)
    except KeyboardInterrupt:
        pass
    finally:
        session.close()
    return 0


def add_remote_commands(sub: Any) -> None:
    """Add the networked subcommands to the main parser's subparsers."""
    _add_serve(sub)
    r = sub.add_parser("robots", help="list the robots serving now")
    _common(r)
    r.set_defaults(func=cmd_robots)

    _add_submit(sub)
    g = sub.add_parser("register", help="register your own photo to the robot's view (preview before submit)")
    _common(g)
    g.add_argument("--robot", required=True)
    g.add_argument("--image", required=True, help="your photo of the robot's floor or table (PNG/JPEG)")
    g.add_argument("--camera-name", help="the robot camera to register to (default: its first)")
    g.add_argument("--overlay", metavar="PNG", help="write your photo with the robot's view outlined")
    g.set_defaults(func=cmd_register)

    j = sub.add_parser("jobs", help="a robot's journal")
    _common(j)
    j.add_argument("--robot", required=True)
    j.add_argument("--job", help="one job, with its result and transitions")
    j.set_defaults(func=cmd_jobs)

    _add_tablet(sub)
    ro = sub.add_parser("router", help="run a Zenoh router for a fleet (see examples/zenoh/router.json5)")
    ro.add_argument("--zenoh-config", help="router config (JSON5)")
    ro.add_argument("--listen", action="append", help="listen endpoint (default tcp/[::]:7447)")
    ro.set_defaults(func=cmd_router)

    for name, text in (("cancel", "cancel a job (the running one by default)"),
                       ("estop", "emergency stop: halt now, refuse motion until resume"),
                       ("resume", "allow motion again after an e-stop")):
        c = sub.add_parser(name, help=text)
        _common(c)
        c.add_argument("--robot", required=True)
        if name == "cancel":
            c.add_argument("--job", help="job id (default: the running job)")
        c.set_defaults(func=cmd_control)


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--connect", help="Zenoh endpoints to connect to (default tcp/127.0.0.1:7447)")
    p.add_argument("--zenoh-config", help="a Zenoh JSON5 config file (routers, TLS, credentials)")
    p.add_argument("--timeout", type=float, default=10.0, help="seconds to wait for a reply")
    p.add_argument("--json", action="store_true", help="machine-readable output")


def _add_serve(sub: Any) -> None:
    """``anyuser serve``: one robot on Zenoh."""
    s = sub.add_parser("serve", help="serve one robot on Zenoh (jobs, events, control, photos)")
    s.add_argument("--robot", required=True, help="registered robot name (anyuser plugins)")
    s.add_argument("--id", help="robot id on the network (default: the robot name)")
    s.add_argument("--scene", help="scene category for household robots (e.g. living_room)")
    s.add_argument("--seed", type=int, help="scene seed")
    s.add_argument("--option", action="append", metavar="KEY=VALUE", help="robot factory option (JSON value)")
    s.add_argument("--journal", help="SQLite journal (default ~/.local/state/anyuser/<id>.sqlite)")
    s.add_argument("--journal-recover", action="store_true",
                   help="move a corrupt journal aside (JOURNAL.corrupt-<ms>) and start a new one")
    s.add_argument("--journal-keep", type=int, default=1000,
                   help="ended jobs the journal keeps, newest first (0: all)")
    s.add_argument("--journal-keep-days", type=float, default=30.0,
                   help="ended jobs older than this are pruned (0: never)")
    s.add_argument("--journal-max-mb", type=float, default=1024.0,
                   help="the journal's size cap in MiB: the oldest ended jobs make room, else a new "
                        "job is refused journal_full (0: no cap)")
    s.add_argument("--deadman-s", type=float, default=0.0,
                   help="while a job runs, e-stop after this many seconds with no link to any router "
                        "or peer (no one could stop the robot; 0: off, for one machine)")
    s.add_argument("--queue", type=int, default=8, help="jobs waiting at most (then: busy)")
    s.add_argument("--listen", action="append", help="Zenoh listen endpoint (repeatable)")
    s.add_argument("--connect", action="append", help="Zenoh connect endpoint (repeatable)")
    s.add_argument("--zenoh-config", help="a Zenoh JSON5 config file instead of the loopback defaults")
    s.add_argument("--record", metavar="DIR", help="write a rerun recording of every job into DIR")
    s.add_argument("--policy-option", action="append", metavar="KEY=VALUE",
                   help="options of the jobs' policies, e.g. checkpoint=FILE for --policy learned jobs")
    s.set_defaults(func=cmd_serve)


def _add_submit(sub: Any) -> None:
    """``anyuser submit``: a sketch job to a robot."""
    m = sub.add_parser("submit", help="submit a sketch job to a robot")
    _common(m)
    m.add_argument("--robot", required=True)
    src = m.add_mutually_exclusive_group(required=True)
    src.add_argument("--image", help="the photo the sketch was drawn on (PNG/JPEG)")
    src.add_argument("--snapshot", metavar="CAMERA", help="sketch on the robot's current photo from CAMERA")
    m.add_argument("--camera", help="camera model JSON of --image (anyuser.camera/1)")
    m.add_argument("--plane-points", metavar="FILE",
                   help="instead of --camera: 4+ points of --image with their plane coordinates, "
                        'JSON [{"px": [u, v], "plane": [x, y]}, ...]')
    m.add_argument("--register-to", metavar="CAMERA",
                   help="instead of --camera: register --image (your own photo) to a fresh photo from the "
                        "robot's CAMERA")
    m.add_argument("--sketch", required=True, help="anyuser.sketch/1 JSON")
    m.add_argument("--text", help="optional language cue")
    m.add_argument("--policy", help="rules (default) or learned")
    m.add_argument("--policy-option", action="append", metavar="KEY=VALUE",
                   help="must match the worker's own --policy-option (it loads only what it was given)")
    m.add_argument("--job-id", help="client job id (resubmitting it is idempotent)")
    m.add_argument("--param", action="append", metavar="KEY=VALUE", help="execution parameter")
    m.add_argument("--wait", action="store_true", help="stream progress and print the result")
    m.add_argument("--wait-timeout", type=float, default=900.0)
    m.set_defaults(func=cmd_submit)


def _add_tablet(sub: Any) -> None:
    """``anyuser tablet``: the touch page, bridged to Zenoh."""
    t = sub.add_parser("tablet", help="serve the touch web page for sketching jobs (bridged to Zenoh)")
    _common(t)
    t.add_argument("--port", type=int, default=8080, help="HTTP port (0: any free one)")
    t.add_argument("--host", default="127.0.0.1", help="interface to bind (0.0.0.0: the whole network)")
    t.add_argument("--token", help="the session token pages must carry (default: none on loopback, a "
                                   "random one printed at start beyond it)")
    t.add_argument("--allow-host", action="append", metavar="NAME",
                   help="another host name the page is reached by (Host and Origin allow-list)")
    t.add_argument("--operator-token", help="the operator's token (cancel any job, resume after an "
                                            "e-stop; default: the loopback page is the operator's, a "
                                            "random one printed at start beyond it)")
    t.add_argument("--tls-cert", help="a PEM certificate: serve the page over HTTPS (with --tls-key)")
    t.add_argument("--tls-key", help="the certificate's private key (PEM)")
    t.add_argument("--study", metavar="DIR", help="run the user study: the page records each task a "
                                                  "participant consents to, here (sessions.jsonl)")
    t.add_argument("--study-tasks", metavar="FILE", help="the study's tasks, a JSON list of {id, "
                                                         "instruction, robot?} (default: the paper's two)")
    t.set_defaults(func=cmd_tablet)
