"""``anyuser model``: pre-train φ_V, train the network, evaluate a policy, export a checkpoint."""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
from typing import Any

from anyuser.cli._common import parse_kv, print_json
from anyuser.errors import require


class _Bars:
    """One rich progress bar per phase (``progress(what, done, total)``)."""

    def __init__(self, quiet: bool):
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

        self.p = Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                          TimeRemainingColumn(), transient=True, disable=quiet)
        self.tasks: dict[str, Any] = {}

    def __enter__(self) -> _Bars:
        self.p.__enter__()
        return self

    def __exit__(self, *exc: Any) -> None:
        self.p.__exit__(*exc)

    def __call__(self, what: str, done: int, total: int) -> None:
        if what not in self.tasks:
            self.tasks[what] = self.p.add_task(what, total=total)
        self.p.update(self.tasks[what], completed=done)


def _encoders(args: argparse.Namespace) -> dict[str, dict[str, Any]]:
    return {"sketch": {"name": args.sketch, "options": parse_kv(args.sketch_option, "sketch-option")},
            "vision": {"name": args.vision, "options": parse_kv(args.vision_option, "vision-option")},
            "text": {"name": args.text, "options": parse_kv(args.text_option, "text-option")}}


def cmd_pretrain(args: argparse.Namespace) -> int:
    require("torch", extra="learned", what="anyuser model pretrain-vision")  # named, not a bare ImportError
    from anyuser.training.pretrain import PretrainConfig, pretrain_vision

    cfg = PretrainConfig(args.data, args.out, args.epochs, args.batch_size, device=args.device,
                         limit=args.limit)
    with _Bars(args.json) as bars:
        row = pretrain_vision(cfg, bars)
    if args.json:
        print_json(row)
    else:
        print(f"wrote {Path(args.out) / 'household_cnn.pt'}: {row}")
    return 0


def cmd_train(args: argparse.Namespace) -> int:
    require("torch", extra="learned", what="anyuser model train")  # named, not a bare ImportError
    from anyuser.training.train import TrainConfig, train

    cfg = TrainConfig(args.data, args.out, args.stage, args.epochs, args.batch_size, args.lr, seed=args.seed,
                      device=args.device, resume=args.resume, encoders=_encoders(args), limit=args.limit)
    rank = int(os.environ.get("RANK", "0"))  # under torchrun, process 0 reports
    with _Bars(args.json or rank != 0) as bars:
        last = train(cfg, bars)
    if rank != 0:
        return 0
    rows = [json.loads(x) for x in (Path(args.out) / "metrics.jsonl").read_text().splitlines() if x]
    if args.json:
        print_json({"checkpoint": str(last), "metrics": rows[-1] if rows else None})
    else:
        curves = Path(args.out) / "curves.png"
        print(f"checkpoint {last}; last epoch: {rows[-1] if rows else '-'}; curves {curves}")
    return 0


def cmd_eval(args: argparse.Namespace) -> int:
    from anyuser.training.evaluate import evaluate_policy

    res = evaluate_policy(args.data, args.split, args.policy, parse_kv(args.policy_option, "policy-option"),
                          ablate=args.ablate, prompt=args.prompt, out_dir=args.out, limit=args.limit)
    if args.json:
        print_json(res)
        return 0
    print(f"{res['policy']} on {res['n_tasks']} tasks / {res['n_segments']} segments"
          + (f" (ablated: {args.ablate})" if args.ablate else "") + f", L_0 {res['prompt']}:")
    print(f"  macro accuracy {res['macro_accuracy']}, every segment right {res['task_all_correct']}")
    print(f"  per macro {res['per_macro']}")
    print(f"  check_under {res['check_under']}, keep-out IoU {res.get('keepout_iou')}")
    print(f"  per constraint {res['per_constraint']}; phrasing {res['phrasing']}")
    if res.get("confusion_png"):
        print(f"  confusion matrix {res['confusion_png']}")
    return 0


def cmd_export(args: argparse.Namespace) -> int:
    require("torch", extra="learned", what="anyuser model export")  # named, not a bare ImportError
    from anyuser.model.checkpoint import export

    path, size = export(args.checkpoint, args.out)
    print(f"wrote {path} ({size / 1e6:.1f} MB)")
    return 0


def add_model_commands(sub: Any) -> None:
    """Add ``model`` and its subcommands."""
    m = sub.add_parser("model", help="the AnyUser network: pre-train φ_V, train, evaluate, export")
    msub = m.add_subparsers(dest="model_command", required=True)

    def common(p: argparse.ArgumentParser) -> None:
        p.add_argument("--data", required=True, help="a HouseholdSketch-Sim folder (dataset generate)")
        p.add_argument("--device", default="cpu", help="cpu or cuda")
        p.add_argument("--limit", type=int, help="only the first N tasks (quick runs)")
        p.add_argument("--json", action="store_true", help="machine-readable output")

    p = msub.add_parser("pretrain-vision", help="pre-train the offline vision encoder on the renders")
    common(p)
    p.add_argument("--out", required=True)
    p.add_argument("--epochs", type=int, default=8)
    p.add_argument("--batch-size", type=int, default=32)
    p.set_defaults(func=cmd_pretrain)

    t = msub.add_parser("train", help="train the network (stage sketch: φ_S on keypoints; full: end to end)")
    common(t)
    t.add_argument("--out", required=True, help="run folder: checkpoints, metrics.jsonl, curves.png")
    t.add_argument("--stage", choices=["sketch", "full"], default="full")
    t.add_argument("--epochs", type=int, default=30)
    t.add_argument("--batch-size", type=int, default=32)
    t.add_argument("--lr", type=float, default=1e-3)
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--resume", action="store_true", help="continue from OUT/last.pt")
    for kind, default in (("sketch", "sketch_conv"), ("vision", "household_cnn"), ("text", "minilm")):
        t.add_argument(f"--{kind}", default=default, help=f"{kind} encoder (anyuser plugins)")
        t.add_argument(f"--{kind}-option", action="append", metavar="KEY=VALUE")
    t.set_defaults(func=cmd_train)

    e = msub.add_parser("eval", help="a policy's macro decisions on a dataset split (no execution)")
    common(e)
    e.add_argument("--split", default="test")
    e.add_argument("--policy", default="learned")
    e.add_argument("--policy-option", action="append", metavar="KEY=VALUE", help="e.g. checkpoint=FILE")
    e.add_argument("--ablate", choices=["image", "sketch", "language"])
    e.add_argument("--prompt", choices=["zero", "one"], default="zero",
                   help="L_0 zero-shot or with one worked example (the learned policy's text channel)")
    e.add_argument("--out", help="write the confusion-matrix PNG and the JSON here")
    e.set_defaults(func=cmd_eval)

    x = msub.add_parser("export", help="a training checkpoint without optimiser state (what ships)")
    x.add_argument("checkpoint")
    x.add_argument("--out", required=True)
    x.set_defaults(func=cmd_export)
