"""The command-line client: ``affnas submit|status|results|front|cancel|report`` (CONTRACT §5), over
:mod:`affnas.client`.

The server and key come from ``--url``/``--key``, else ``AFFNAS_URL``/``AFFNAS_KEY``
(default URL :data:`affnas.client.DEFAULT_URL`). Exit status: 0 done; 2 for what the user
can correct (bad arguments, a field the server refused, a refused key, an unknown
search, no server at the URL); 1 for the server's failures, and for ``status --watch``
of a search that ended other than succeeded.
"""

from __future__ import annotations

import argparse
import json
import os
import secrets
import shutil
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, TextIO

from affnas.client import ApiError, Run, Search
from affnas.client_arguments import client_of, interval, search_id, server_options, server_url
from affnas.errors import CommandError
from affnas.results_table import (
    CLASSES,
    CSV_FIELDS,
    RESULT_FIELDS,
    as_csv,
    as_table,
    front_table,
    has_front,
    result_rows,
    search_line,
)
from affnas.submit_options import SUBMIT_DESCRIPTION, search_fields, submit_body, submit_parser, with_flags
from core.states import BARRIER_DONE, CandidateStatus, SearchStatus

__all__ = ["CLASSES", "CSV_FIELDS", "RESULT_FIELDS", "add_parser", "bar"]

FORMATS = ("table", "csv", "json")
FRONT_FORMATS = ("table", "json")
DEFAULT_INTERVAL_S = 2.0
BAR_WIDTH = 24


# -- parsers -------------------------------------------------------------------------------
def add_parser(sub: Any) -> None:
    server = server_options()
    # The search's options are read from the server's document when the command runs (submit_parser): this
    # parser takes the server's, and hands the rest over (``takes_extra``).
    submit = sub.add_parser("submit", parents=[server], add_help=False, allow_abbrev=False,
                            help="submit a search; prints its id alone", description=SUBMIT_DESCRIPTION)
    submit.add_argument("-h", "--help", action="store_true",
                        help="show the search's options, as the server describes them, and exit")
    submit.set_defaults(handler=run_submit, takes_extra=True)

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
                             "validation accuracy, and the final model's test accuracy once trained. A pareto "
                             "search: a row per member of its front, fastest first, with its rank and its final "
                             "model's figures where it has one.")
    results.add_argument("id", type=search_id, metavar="ID", help="search id")
    results.add_argument("--format", choices=FORMATS, default="table", help="output format (default: %(default)s)")
    results.set_defaults(handler=run_results)

    front = sub.add_parser("front", parents=[server], help="a pareto search's front and its hypervolume",
                           description="The non-dominated trained candidates of a pareto search (fastest first: "
                           "rank, error, latency, arena, final training, genome) and the front's hypervolume by "
                           "generation; a threshold search has none (exit status 2).")
    front.add_argument("id", type=search_id, metavar="ID", help="search id")
    front.add_argument("--format", choices=FRONT_FORMATS, default="table",
                       help="output format (default: %(default)s; json: the API's answer)")
    front.set_defaults(handler=run_front)

    cancel = sub.add_parser("cancel", parents=[server], help="cancel a search; prints its status")
    cancel.add_argument("id", type=search_id, metavar="ID", help="search id")
    cancel.set_defaults(handler=run_cancel)

    report = sub.add_parser("report", parents=[server], help="download a search's self-contained HTML report")
    report.add_argument("id", type=search_id, metavar="ID", help="search id")
    report.add_argument("-o", "--output", required=True, type=Path, metavar="FILE.html", help="file to write")
    report.set_defaults(handler=run_report)


# -- submit --------------------------------------------------------------------------------
def run_submit(args: argparse.Namespace) -> int:
    if args.help:
        try:
            fields = search_fields(server_url(args))
        except ApiError as exc:
            submit_parser([]).print_help()
            raise type(exc)(f"cannot list the search's options, which the server describes: {exc}") from None
        submit_parser(fields).print_help()
        return 0
    with client_of(args) as client:  # a bad --url or a missing key is named before anything is sent
        fields = search_fields(client.url)
        options = submit_parser(fields).parse_args(args.extra)  # a malformed value exits 2, naming its option
        try:
            search = client.submit(submit_body(fields, options))
        except CommandError as exc:
            raise type(exc)(with_flags(str(exc), fields)) from None
    print(search["id"])
    return 0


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
    finals = run.get("finals") or []
    final_text = final["status"] if final else "not started"
    if len(finals) > 1:  # a pareto run's members of the front
        tally: dict[str, int] = {}
        for each in finals:
            tally[each["status"]] = tally.get(each["status"], 0) + 1
        final_text = f"{len(finals)} front members: " + ", ".join(f"{n} {s}" for s, n in tally.items())
    lines = [
        f"  run {run['id']} x{run['multiplier']:g}: {run['status']}, threshold {run['flops_threshold'] / 1e6:.2f} "
        f"MFlops, generation {run['generation']} of {search['generations']} {bar(done, planned)}",
        f"      children: {by_status}; best: {best_text}; final training: {final_text}",
    ]
    for error in (run["error"], *(f["error"] for f in (finals or ([final] if final else [])))):
        if error:
            lines.append(f"      error: {error}")
    return lines


SIMULATED_NOTE = ("SIMULATED: its results were made up by the simulated trainer (AFFNAS_TRAINER=simulated, for "
                  "benchmarks of the orchestration only), not trained")


def status_lines(search: Search) -> list[str]:
    """The whole status block of ``search``."""
    progress = search["progress"]
    lines = [
        f"search {search['id']}: {search['status']} (dataset {search['dataset']}, device {search['device']}, "
        f"{search['precision']} under {', '.join(search['constraints'])}, "
        f"{len(search['runs'])} runs of {search['generations']} generations x {search['children']} children)",
        f"  children {bar(progress['children_done'], progress['children_planned'])}, "
        f"final trainings {progress['finals_done']}/{progress['finals_planned']}",
    ]
    if search.get("simulated"):
        lines.append(f"  {SIMULATED_NOTE}")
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
        search = client.search(args.id)
        front = client.front(args.id) if has_front(search) else None
    rows = result_rows(search, front)
    if args.format == "json":
        sys.stdout.write(json.dumps(rows, indent=2) + "\n")
    elif args.format == "csv":
        sys.stdout.write(as_csv(rows))
    else:
        sys.stdout.write(search_line(search) + "\n" + as_table(rows))
    return 0


def run_front(args: argparse.Namespace) -> int:
    with client_of(args) as client:
        front, answer = client.front_answer(args.id)
    sys.stdout.write(json.dumps(answer, indent=2) + "\n" if args.format == "json" else front_table(front))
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
