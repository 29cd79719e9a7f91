"""Entry point of the `affnas` console script (CONTRACT §3).

Each command lives in its own module and is imported only when it runs, so that
`affnas describe` or `affnas serve` never load torch.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from affnas.errors import CommandError

DESCRIPTION = (
    "Hardware-aware neural architecture search for tiny affordance-segmentation networks on microcontrollers."
)

# command module → it defines add_parser(subparsers), which sets `handler` (and `takes_extra` if the command
# parses the rest of its arguments itself, as `submit` does once it has read the server's options).
COMMAND_MODULES: tuple[str, ...] = (
    "affnas.describe",
    "affnas.worker_commands",
    "affnas.server_commands",
    "affnas.worker_token_commands",
    "affnas.demo",
    "affnas.client_commands",
    "affnas.board_commands",
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="affnas", description=DESCRIPTION)
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMAND_MODULES:
        importlib.import_module(name).add_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args, extra = parser.parse_known_args(argv)
    if extra and not getattr(args, "takes_extra", False):
        parser.error(f"unrecognized arguments: {' '.join(extra)}")
    args.extra = extra
    try:
        status: int = args.handler(args)
    except CommandError as exc:
        print(f"affnas {args.command}: error: {exc}", file=sys.stderr)
        return exc.exit_status
    except KeyboardInterrupt:
        return 130
    return status


if __name__ == "__main__":
    sys.exit(main())
