"""The command-line client: ``affnas submit|status|results|cancel|report`` (CONTRACT §5), over :mod:`affnas.client`.

The server and key come from ``--url``/``--key``, else ``AFFNAS_URL``/``AFFNAS_KEY``
(default URL :data:`affnas.client.DEFAULT_URL`). Exit status: 0 done; 2 for what the user
can correct (bad arguments, a field the server refused, a refused key, an unknown
search, no server at the URL); 1 for the server's failures, and for ``status --watch``
of a search that ended other than succeeded.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import secrets
import shutil
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, TextIO

from affnas.client import DEFAULT_URL, Client, Run, Search
from affnas.errors import CommandError
from affnas.results_table import CLASSES, CSV_FIELDS, RESULT_FIELDS, as_csv, as_table, result_rows
from core.states import BARRIER_DONE, CandidateStatus, SearchStatus
from search_space.concepts import FIDELITIES, REACHES, STRATEGIES, parameters
from search_space.registry import Registry, spoken

__all__ = ["CLASSES", "CSV_FIELDS", "RESULT_FIELDS", "add_parser", "bar", "multipliers", "submit_body"]

FORMATS = ("table", "csv", "json")
DEFAULT_INTERVAL_S = 2.0
BAR_WIDTH = 24

SUBMIT_FLAGS: dict[str, str] = {
    "dataset": "--dataset", "flops_multipliers": "--multipliers", "generations": "--generations",
    "children": "--children", "epochs": "--epochs", "seed": "--seed", "base_flops": "--base-flops",
    "device": "--device", "strategy": "--strategy", "mutation": "--mutation", "fidelity": "--fidelity",
    "inherit": "--inherit", **{owned.parameter.name: "--" + owned.parameter.name.replace("_", "-")
                               for owned in parameters()},
}
"""Request field → the option of ``affnas submit`` that sets it (the body's names are the API's)."""


# -- argument types ------------------------------------------------------------------------
def multipliers(text: str) -> list[float]:
    """``0.25,1`` → ``[0.25, 1.0]`` (their range is the server's to check)."""
    values = []
    for part in text.split(","):
        try:
            value = float(part)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{part.strip()!r} is not a number (give e.g. 0.25,1,2)") from None
        if not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"{part.strip()!r} is not a finite number")
        values.append(value)
    return values


def search_id(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"a search id is a positive integer, not {text!r}")
    return value


def interval(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not 0.1 <= value <= 3600:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number of seconds in [0.1, 3600]")
    return value


# -- parsers -------------------------------------------------------------------------------
def add_parser(sub: Any) -> None:
    server = argparse.ArgumentParser(add_help=False)
    group = server.add_argument_group("server")
    group.add_argument("--url", default=None, help=f"the affnas server (default: $AFFNAS_URL, else {DEFAULT_URL})")
    group.add_argument("--key", default=None, help="the team's API key (default: $AFFNAS_KEY)")

    submit = sub.add_parser("submit", parents=[server], help="submit a search; prints its id alone",
                            description="Submit a search (POST /searches). Options left out take the server's "
                            "defaults; the server says which fields it needs.")
    submit.add_argument("--dataset", required=True, metavar="NAME", help="a dataset of GET /datasets")
    submit.add_argument("--multipliers", type=multipliers, metavar="M[,M...]",
                        help="Flops threshold multipliers, one run each, e.g. 0.25,1 (server default: the paper's)")
    submit.add_argument("--generations", type=int, metavar="G", help="generations per run")
    submit.add_argument("--children", type=int, metavar="C", help="children (λ) per generation")
    submit.add_argument("--epochs", type=int, metavar="E", help="training epochs per child")
    submit.add_argument("--seed", type=int, metavar="S", help="seed of mutation and training")
    submit.add_argument("--base-flops", type=int, metavar="F", help="Flops of multiplier 1")
    submit.add_argument("--device", metavar="NAME", help="device profile of the Flops → latency model")
    for flag, registry, metavar in (("--strategy", STRATEGIES, "NAME"), ("--mutation", REACHES, "REACH"),
                                    ("--fidelity", FIDELITIES, "NAME")):
        submit.add_argument(flag, choices=registry.names(), metavar=metavar, help=_choices_text(registry))
    for owned in parameters():
        submit.add_argument(SUBMIT_FLAGS[owned.parameter.name], type=int, metavar=owned.parameter.name.upper(),
                            help=owned.parameter.description)
    submit.add_argument("--inherit", action="store_const", const=True,
                        help="children start from their parent's trained weights")
    submit.set_defaults(handler=run_submit)

    status = sub.add_parser("status", parents=[server], help="a search's progress, per run",
                            description="A search's status and, per run, its generation, children by status, "
                            "best so far and final training.")
    status.add_argument("id", type=search_id, metavar="ID", help="search id")
    status.add_argument("--watch", action="store_true",
                        help="redraw until the search finishes; exit 0 if it succeeded, else 1")
    status.add_argument("--interval", type=interval, default=DEFAULT_INTERVAL_S, metavar="SECONDS",
                        help="seconds between polls with --watch (default: %(default)s)")
    status.set_defaults(handler=run_status)

    results = sub.add_parser("results", parents=[server], help="the best network of each run (Table I)",
                             description="The best candidate of each run: genome, cost, fit and per-class "
                             "validation accuracy, and the final model's test accuracy once trained.")
    results.add_argument("id", type=search_id, metavar="ID", help="search id")
    results.add_argument("--format", choices=FORMATS, default="table", help="output format (default: %(default)s)")
    results.set_defaults(handler=run_results)

    cancel = sub.add_parser("cancel", parents=[server], help="cancel a search; prints its status")
    cancel.add_argument("id", type=search_id, metavar="ID", help="search id")
    cancel.set_defaults(handler=run_cancel)

    report = sub.add_parser("report", parents=[server], help="download a search's self-contained HTML report")
    report.add_argument("id", type=search_id, metavar="ID", help="search id")
    report.add_argument("-o", "--output", required=True, type=Path, metavar="FILE.html", help="file to write")
    report.set_defaults(handler=run_report)


def _choices_text(registry: Registry[Any]) -> str:
    """``evolution (default), random or aging``: the registered names, the default marked."""
    return spoken([f"{name} (default)" if name == registry.default else name for name in registry.names()])


def client_of(args: argparse.Namespace) -> Client:
    """The client of ``--url``/``--key``, else of ``AFFNAS_URL``/``AFFNAS_KEY``."""
    url = args.url or os.environ.get("AFFNAS_URL") or DEFAULT_URL
    return Client(url, args.key if args.key is not None else os.environ.get("AFFNAS_KEY"))


# -- submit --------------------------------------------------------------------------------
def submit_body(args: argparse.Namespace) -> dict[str, Any]:
    """The request body: the options given, under the API's names (the rest is the server's to default)."""
    values = {"dataset": args.dataset, "flops_multipliers": args.multipliers, "generations": args.generations,
              "children": args.children, "epochs": args.epochs, "seed": args.seed, "base_flops": args.base_flops,
              "device": args.device, "strategy": args.strategy, "mutation": args.mutation,
              "fidelity": args.fidelity, "inherit": args.inherit,
              **{owned.parameter.name: getattr(args, owned.parameter.name) for owned in parameters()}}
    return {name: value for name, value in values.items() if value is not None}


def run_submit(args: argparse.Namespace) -> int:
    with client_of(args) as client:
        try:
            search = client.submit(submit_body(args))
        except CommandError as exc:
            raise type(exc)(_with_flags(str(exc))) from None
    print(search["id"])
    return 0


def _with_flags(message: str) -> str:
    """A refused field's line, with the option that sets it: ``epochs: Field required (--epochs)``."""
    lines = []
    for line in message.split("\n"):
        name = line.strip().split(":", 1)[0].split(".", 1)[0]
        lines.append(f"{line} ({SUBMIT_FLAGS[name]})" if line.startswith("  ") and name in SUBMIT_FLAGS else line)
    return "\n".join(lines)


# -- status --------------------------------------------------------------------------------
def bar(done: int, total: int, width: int = BAR_WIDTH) -> str:
    """``[#####.....] 12/32``."""
    filled = min(width, width * done // total) if total > 0 else 0
    return "[" + "#" * filled + "." * (width - filled) + f"] {done}/{total}"


def run_lines(run: Run, search: Search) -> list[str]:
    """Two lines on one run: where its generations are, and what its children, best and final training are."""
    counts = run["candidate_counts"]
    planned = search["generations"] * search["children"]
    done = sum(counts.get(s, 0) for s in BARRIER_DONE)
    by_status = ", ".join(f"{counts[s]} {s}" for s in CandidateStatus if counts.get(s)) or "none yet"
    best = run["best"]
    accuracy = best["val_accuracy"] if best else None
    best_text = ("none yet" if best is None else
                 f"{accuracy['mean']:.3f} mean val accuracy (candidate {best['id']})" if accuracy else
                 f"candidate {best['id']} (no validation accuracy)")
    final = run["final"]
    final_text = final["status"] if final else "not started"
    lines = [
        f"  run {run['id']} x{run['multiplier']:g}: {run['status']}, threshold {run['flops_threshold'] / 1e6:.2f} "
        f"MFlops, generation {run['generation']} of {search['generations']} {bar(done, planned)}",
        f"      children: {by_status}; best: {best_text}; final training: {final_text}",
    ]
    for error in (run["error"], final["error"] if final else None):
        if error:
            lines.append(f"      error: {error}")
    return lines


def status_lines(search: Search) -> list[str]:
    """The whole status block of ``search``."""
    progress = search["progress"]
    lines = [
        f"search {search['id']}: {search['status']} (dataset {search['dataset']}, device {search['device']}, "
        f"{len(search['runs'])} runs of {search['generations']} generations x {search['children']} children)",
        f"  children {bar(progress['children_done'], progress['children_planned'])}, "
        f"final trainings {progress['finals_done']}/{progress['finals_planned']}",
    ]
    if search["status_reason"]:
        lines.append(f"  reason: {search['status_reason']}")
    for run in search["runs"]:
        lines += run_lines(run, search)
    return lines


def is_finished(search: Search) -> bool:
    try:
        return SearchStatus(search["status"]).is_finished()
    except ValueError:  # a status this client does not know: a newer server's; keep watching
        return False


class Screen:
    """Shows successive blocks: redrawn in place on a terminal, one after the other elsewhere."""

    def __init__(self, out: TextIO) -> None:
        self.out = out
        self.tty = out.isatty()
        self.shown = 0

    def show(self, lines: Sequence[str]) -> None:
        if self.tty:
            width = shutil.get_terminal_size().columns - 1  # a wrapped line would throw the redraw off
            up = f"\x1b[{self.shown}F" if self.shown else ""
            self.out.write(up + "".join(f"\x1b[2K{line[:width]}\n" for line in lines) + "\x1b[J")
            self.shown = len(lines)
        else:
            if self.shown:
                self.out.write("\n")
            self.out.write("\n".join(lines) + "\n")
            self.shown += 1
        self.out.flush()


def watch(fetch: Callable[[], Search], screen: Screen, interval_s: float,
          sleep: Callable[[float], None] = time.sleep) -> Search:
    """Shows ``fetch()`` every ``interval_s`` seconds until the search has finished; the last answer."""
    while True:
        search = fetch()
        screen.show(status_lines(search))
        if is_finished(search):
            return search
        sleep(interval_s)


def run_status(args: argparse.Namespace) -> int:
    with client_of(args) as client:
        if not args.watch:
            print("\n".join(status_lines(client.search(args.id))))
            return 0
        search = watch(lambda: client.search(args.id), Screen(sys.stdout), args.interval)
    return 0 if search["status"] == SearchStatus.SUCCEEDED else 1


# -- results -------------------------------------------------------------------------------
def run_results(args: argparse.Namespace) -> int:
    with client_of(args) as client:
        rows = result_rows(client.search(args.id))
    if args.format == "json":
        sys.stdout.write(json.dumps(rows, indent=2) + "\n")
    elif args.format == "csv":
        sys.stdout.write(as_csv(rows))
    else:
        sys.stdout.write(as_table(rows))
    return 0


# -- cancel --------------------------------------------------------------------------------
def run_cancel(args: argparse.Namespace) -> int:
    with client_of(args) as client:
        search = client.cancel(args.id)
    print(f"search {search['id']}: {search['status']}")
    return 0


# -- report --------------------------------------------------------------------------------
def write_atomically(path: Path, data: bytes) -> None:
    """``path`` holds ``data`` entirely or is left as it was: a temporary file beside it, then a rename."""
    directory = path.parent
    if not directory.is_dir():
        raise CommandError(f"-o: the directory {directory} does not exist")
    if path.is_dir():
        raise CommandError(f"-o: {path} is a directory")
    temp = directory / f".{path.name}.{secrets.token_hex(4)}.tmp"
    try:
        fd = os.open(temp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)  # the umask applies, as for any new file
        with os.fdopen(fd, "wb") as out:
            out.write(data)
            out.flush()
            os.fsync(out.fileno())
        os.replace(temp, path)
    except OSError as exc:
        temp.unlink(missing_ok=True)
        raise CommandError(f"-o: cannot write {path}: {exc.strerror or exc}") from None


def run_report(args: argparse.Namespace) -> int:
    with client_of(args) as client:
        html = client.report_html(args.id)
    write_atomically(args.output, html)
    print(args.output)
    return 0
