"""The ``anyuser`` command: parse, build config, call one library function, render.

One module per command group: :mod:`~anyuser.cli.local` (no network),
:mod:`~anyuser.cli.remote` (robots on Zenoh), :mod:`~anyuser.cli.dataset`. Only the CLI
configures logging and maps :class:`~anyuser.errors.AnyuserError` to exit codes.
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
from collections.abc import Sequence

from anyuser.cli._common import EXIT_FAIL, EXIT_INVALID, print_json
from anyuser.errors import AnyuserError

__all__ = ["build_parser", "main"]


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every subcommand."""
    from anyuser.cli.bench import add_benchmark_commands
    from anyuser.cli.dataset import add_dataset_commands
    from anyuser.cli.local import add_local_commands
    from anyuser.cli.model import add_model_commands
    from anyuser.cli.remote import add_remote_commands
    from anyuser.cli.study import add_study_commands

    p = argparse.ArgumentParser(prog="anyuser", description="Instruct robots by drawing on a photo.")
    p.add_argument("-v", "--verbose", action="count", default=0, help="more logging")
    sub = p.add_subparsers(dest="command", required=True)
    add_local_commands(sub)
    add_remote_commands(sub)
    add_dataset_commands(sub)
    add_model_commands(sub)
    add_benchmark_commands(sub)
    add_study_commands(sub)
    _add_plugin_commands(sub)
    return p


def _add_plugin_commands(sub: argparse._SubParsersAction) -> None:
    """The subcommands plugins register (``anyuser_register_commands``); a plugin may not take
    a built-in command's name."""
    from anyuser.errors import PluginError
    from anyuser.plugins import get_catalog

    for name, reg in get_catalog().commands.items():
        if name in sub.choices:
            raise PluginError(f"plugin {reg.plugin!r} registers the command {name!r}, which is built in",
                              code="duplicate_command", field=reg.plugin)
        c = sub.add_parser(name, help=f"{reg.spec.help} (plugin {reg.plugin})")
        reg.spec.add_arguments(c)
        c.set_defaults(func=reg.spec.run)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``anyuser`` console script."""
    try:
        parser = build_parser()
    except AnyuserError as exc:  # a broken plugin: said, not a traceback
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_INVALID
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.WARNING - 10 * min(args.verbose, 2),
                        format="%(levelname)s %(name)s: %(message)s")
    try:
        return args.func(args)
    except AnyuserError as exc:
        if getattr(args, "json", False) or args.command == "validate":
            print_json({"schema": "anyuser.error/1", **exc.to_dict()})
        else:
            print(f"error: {exc}", file=sys.stderr)
        return EXIT_INVALID
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:
        # the reader went away (``anyuser segment … | head``): stop quietly, as Unix tools do;
        # stdout is pointed at devnull so the interpreter's final flush does not fail again
        try:
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        except (AttributeError, OSError, ValueError):  # not a real file (captured in a test)
            pass
        return 141  # 128 + SIGPIPE
    except Exception as exc:  # never a traceback for users; ANYUSER_DEBUG=1 shows it
        if os.environ.get("ANYUSER_DEBUG"):
            raise
        print(f"internal error: {type(exc).__name__}: {exc} (set ANYUSER_DEBUG=1 for details)",
              file=sys.stderr)
        return EXIT_FAIL


if __name__ == "__main__":
    sys.exit(main())
