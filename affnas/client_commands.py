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
import math
import os
import secrets
import shutil
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, TextIO

from affnas.client import (
    API_PREFIX,
    DEFAULT_URL,
    OPENAPI_PATH,
    ApiError,
    Client,
    Run,
    Search,
    ServerError,
    openapi_document,
)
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
from core.request_fields import FieldKind, RequestField, SchemaError, request_fields
from core.states import BARRIER_DONE, CandidateStatus, SearchStatus
from search_space.registry import spoken

__all__ = ["CLASSES", "CSV_FIELDS", "RESULT_FIELDS", "add_parser", "bar", "multipliers", "submit_body",
           "submit_parser"]

FORMATS = ("table", "csv", "json")
FRONT_FORMATS = ("table", "json")
DEFAULT_INTERVAL_S = 2.0
BAR_WIDTH = 24

SUBMIT_ROUTE = ("post", API_PREFIX + "/searches")
"""The request ``affnas submit`` sends; its options are the fields of this route's body in the server's document."""
FLAG_SPELLINGS: dict[str, tuple[str, ...]] = {"flops_multipliers": ("--multipliers", "--flops-multipliers")}
"""Request fields whose option is not ``--`` and the name with dashes (``--multipliers``, as it always was)."""
SERVER_FLAGS = frozenset({"-h", "--help", "--url", "--key"})
SUBMIT_DESCRIPTION = (
    "Submit a search (POST /searches). The options are the fields of the request as the server at --url "
    "describes them in its OpenAPI document (GET /openapi.json), with its defaults, bounds and choices; "
    "options left out take the server's defaults, and a value the server refuses is named with its own message "
    "(exit status 2).")


# -- argument types ------------------------------------------------------------------------
def _number(text: str, integer: bool = False) -> float:
    try:
        value = int(text) if integer else float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text.strip()!r} is not {'an integer' if integer else 'a number'}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text.strip()!r} is not a finite number")
    return value


def numbers(text: str, integer: bool = False) -> list[float]:
    """``0.25,1`` → ``[0.25, 1.0]`` (integers if ``integer``; their range is the server's to check)."""
    values = []
    for part in text.split(","):
        try:
            values.append(_number(part, integer))
        except argparse.ArgumentTypeError as exc:
            raise argparse.ArgumentTypeError(f"{exc} (give e.g. {'1,2,4' if integer else '0.25,1,2'})") from None
    return values


def multipliers(text: str) -> list[float]:
    """``0.25,1`` → ``[0.25, 1.0]``: the Flops multipliers of ``--multipliers``."""
    return numbers(text)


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
def server_options() -> argparse.ArgumentParser:
    """The options every client command takes: ``--url`` and ``--key``."""
    server = argparse.ArgumentParser(add_help=False)
    group = server.add_argument_group("server")
    group.add_argument("--url", default=None, help=f"the affnas server (default: $AFFNAS_URL, else {DEFAULT_URL})")
    group.add_argument("--key", default=None, help="the team's API key (default: $AFFNAS_KEY)")
    return server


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


def server_url(args: argparse.Namespace) -> str:
    return str(args.url or os.environ.get("AFFNAS_URL") or DEFAULT_URL)


def client_of(args: argparse.Namespace) -> Client:
    """The client of ``--url``/``--key``, else of ``AFFNAS_URL``/``AFFNAS_KEY``."""
    return Client(server_url(args), args.key if args.key is not None else os.environ.get("AFFNAS_KEY"))


# -- submit --------------------------------------------------------------------------------
def flags_of(field: RequestField) -> tuple[str, ...]:
    """``--children``, ``--base-flops``, ``--multipliers``/``--flops-multipliers``: the options that set ``field``."""
    flags = FLAG_SPELLINGS.get(field.name, ("--" + field.name.replace("_", "-"),))
    return tuple(f"--field-{flag[2:]}" if flag in SERVER_FLAGS else flag for flag in flags)


def _dest(field: RequestField) -> str:
    return "field:" + field.name  # apart from the server's options, whatever the field is called


def _text(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, list):
        return ",".join(_text(v) for v in value)
    if isinstance(value, float):
        return f"{value:g}"
    return json.dumps(value) if isinstance(value, dict) else str(value)


def _one_of(field: RequestField) -> Callable[[str], Any]:
    """The choice whose text is ``text`` (a choice may be a number); else the text, for the server to refuse."""
    def choice(text: str) -> Any:
        return next((c for c in field.choices if _text(c) == text.strip()), text.strip())
    return choice


def _json(text: str) -> Any:
    try:
        return json.loads(text)
    except (json.JSONDecodeError, RecursionError) as exc:
        raise argparse.ArgumentTypeError(f"not JSON ({getattr(exc, 'msg', exc)})") from None


def _value_type(field: RequestField) -> Callable[[str], Any]:
    """How the option's text becomes the field's JSON value (its bounds and choices are the server's to check)."""
    kind = field.kind
    if kind is FieldKind.CHOICE:
        return _one_of(field)
    if kind is FieldKind.CHOICES:
        one = _one_of(field)
        return lambda text: [one(part) for part in text.split(",") if part.strip()]
    if kind in (FieldKind.INTEGER, FieldKind.NUMBER):
        return lambda text: _number(text, kind is FieldKind.INTEGER)
    if kind is FieldKind.NUMBERS:
        return lambda text: numbers(text, field.item_kind is FieldKind.INTEGER)
    if kind is FieldKind.JSON:
        return _json
    return str


def _metavar(field: RequestField) -> str:
    choices = "{" + ",".join(_text(c) for c in field.choices) + "}"
    return {FieldKind.CHOICE: choices if field.choices else "NAME", FieldKind.CHOICES: f"{choices}[,...]",
            FieldKind.INTEGER: "N", FieldKind.NUMBER: "X", FieldKind.NUMBERS: "X[,X...]" if field.item_kind
            is FieldKind.NUMBER else "N[,N...]", FieldKind.JSON: "JSON"}.get(field.kind, "TEXT")


def _help(field: RequestField, fields: Sequence[RequestField]) -> str:
    """The field's description, and what the document says of it: required, bounds, default, owners."""
    notes = ["required"] if field.required else []
    if field.bounds:
        notes.append(("each " if field.kind is FieldKind.NUMBERS else "") + field.bounds)
    if field.has_default and field.default is not None:
        notes.append(f"default: {_text(field.default)}")
    by_name = {f.name: f for f in fields}
    owners = [f"{flags_of(by_name[name])[0] if name in by_name else name} {_text(v)}"
              for name, values in field.parameter_of.items() for v in values]
    if owners:  # offered while any one of them is chosen
        notes.append("with " + spoken(owners))
    text = field.description + (f" [{'; '.join(notes)}]" if notes else "")
    return text.replace("%", "%%")


def submit_parser(fields: Sequence[RequestField]) -> argparse.ArgumentParser:
    """``affnas submit``'s whole parser: the server's options and one option per request field of ``fields``."""
    parser = argparse.ArgumentParser(prog="affnas submit", parents=[server_options()], allow_abbrev=False,
                                     description=SUBMIT_DESCRIPTION)
    group = parser.add_argument_group("the search (the fields of POST /searches, as the server describes them)")
    for field in fields:
        options: dict[str, Any] = {"dest": _dest(field), "default": None, "help": _help(field, fields)}
        if field.kind is FieldKind.BOOLEAN:
            group.add_argument(*flags_of(field), action=argparse.BooleanOptionalAction, **options)
        else:
            group.add_argument(*flags_of(field), type=_value_type(field), metavar=_metavar(field), **options)
    return parser


def submit_body(fields: Sequence[RequestField], options: argparse.Namespace) -> dict[str, Any]:
    """The request body: the options given, under the API's names (the rest is the server's to default)."""
    values = {field.name: getattr(options, _dest(field)) for field in fields}
    return {name: value for name, value in values.items() if value is not None}


def search_fields(url: str) -> list[RequestField]:
    """The fields of ``POST /searches`` as the server at ``url`` describes them."""
    document = openapi_document(url)
    try:
        return request_fields(document, *SUBMIT_ROUTE)
    except SchemaError as exc:
        raise ServerError(f"{url.rstrip('/')}{OPENAPI_PATH}: {exc} (is this an affnas server of this version?)"
                          ) from None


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
            raise type(exc)(_with_flags(str(exc), fields)) from None
    print(search["id"])
    return 0


def _with_flags(message: str, fields: Sequence[RequestField]) -> str:
    """A refused field's line, with the option that sets it: ``epochs: Field required (--epochs)``."""
    flags = {field.name: flags_of(field)[0] for field in fields}
    lines = []
    for line in message.split("\n"):
        name = line.strip().split(":", 1)[0].split(".", 1)[0]
        lines.append(f"{line} ({flags[name]})" if line.startswith("  ") and name in flags else line)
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
