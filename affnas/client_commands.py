"""The command-line client: ``affnas submit|status|results|cancel|report`` (CONTRACT §5), over :mod:`affnas.client`.

The server and key come from ``--url``/``--key``, else ``AFFNAS_URL``/``AFFNAS_KEY``
(default URL :data:`affnas.client.DEFAULT_URL`). Exit status: 0 done; 2 for what the user
can correct (bad arguments, a field the server refused, a refused key, an unknown
search, no server at the URL); 1 for the server's failures, and for ``status --watch``
of a search that ended other than succeeded.
"""

from __future__ import annotations

import argparse
import csv
import io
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
from core.states import BARRIER_DONE, CandidateStatus, SearchStatus
from search_space.classes import ACCURACY_KEYS

CLASSES = ACCURACY_KEYS
FORMATS = ("table", "csv", "json")
DEFAULT_INTERVAL_S = 2.0
BAR_WIDTH = 24

SUBMIT_FLAGS: dict[str, str] = {
    "dataset": "--dataset", "flops_multipliers": "--multipliers", "generations": "--generations",
    "children": "--children", "epochs": "--epochs", "seed": "--seed", "base_flops": "--base-flops",
    "device": "--device", "strategy": "--strategy", "mutation": "--mutation", "population": "--population",
    "sample_size": "--sample-size", "fidelity": "--fidelity", "eta": "--eta", "inherit": "--inherit",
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
    submit.add_argument("--strategy", metavar="NAME", help="evolution (default), random or aging")
    submit.add_argument("--mutation", metavar="REACH", help="step (default) or resample")
    submit.add_argument("--population", type=int, metavar="P", help="aging: population")
    submit.add_argument("--sample-size", type=int, metavar="S", help="aging: tournament sample")
    submit.add_argument("--fidelity", metavar="NAME", help="full (default) or halving")
    submit.add_argument("--eta", type=int, metavar="N", help="halving: the best 1/N of a rung go on (default 3)")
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
              "population": args.population, "sample_size": args.sample_size, "fidelity": args.fidelity,
              "eta": args.eta, "inherit": args.inherit}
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
RESULT_FIELDS = ("run", "multiplier", "flops_threshold", "run_status", "candidate", "genome", "hash", "flops",
                 "params", "predicted_latency_s", "peak_ram_bytes", "flash_bytes", "fits_device", "val_accuracy",
                 "final_status", "test_accuracy", "fp32_arena_bytes", "int8_arena_bytes", "int8_flash_bytes",
                 "int8_test_accuracy")
"""The keys of a ``results`` row (``--format json``); the ``*_accuracy`` ones are per-class objects. The arena and
int8 figures are the final model's as TensorFlow Lite Micro measured them (None without its TFLite files)."""
CSV_FIELDS = tuple(f"{name}_{c}" if name.endswith("_accuracy") else name
                   for name in RESULT_FIELDS for c in (CLASSES if name.endswith("_accuracy") else ("",)))
"""The csv columns: a row's keys with each accuracy spread over ``<split>_accuracy_<class>``."""
_BEST_FIELDS = ("flops", "params", "predicted_latency_s", "peak_ram_bytes", "flash_bytes", "fits_device")


def result_row(run: Run) -> dict[str, Any]:
    """A run's best candidate's Table I fields, and its final model's test accuracy (None where there is none)."""
    best = run["best"]
    final = run["final"]
    metrics = final["metrics"] if final and final["metrics"] else {}
    test = metrics.get("test_accuracy")
    int8_test = ((metrics.get("tflite") or {}).get("int8") or {}).get("test_accuracy")
    measured = final.get("measured") if final else None
    row: dict[str, Any] = dict.fromkeys(RESULT_FIELDS)
    row.update(run=run["id"], multiplier=run["multiplier"], flops_threshold=run["flops_threshold"],
               run_status=run["status"], final_status=final["status"] if final else None,
               test_accuracy={c: test.get(c) for c in CLASSES} if isinstance(test, dict) else None,
               int8_test_accuracy={c: int8_test.get(c) for c in CLASSES} if isinstance(int8_test, dict) else None)
    if measured:
        row.update(fp32_arena_bytes=measured["fp32"]["arena_bytes"], int8_arena_bytes=measured["int8"]["arena_bytes"],
                   int8_flash_bytes=measured["int8"]["flash_bytes"])
    if best is not None:
        row.update({name: best[name] for name in _BEST_FIELDS})  # type: ignore[literal-required]
        row.update(candidate=best["id"], genome=best["canonical"], hash=best["hash"],
                   val_accuracy=dict(best["val_accuracy"]) if best["val_accuracy"] else None)
    return row


def result_rows(search: Search) -> list[dict[str, Any]]:
    return [result_row(run) for run in search["runs"]]


def flat(row: dict[str, Any]) -> dict[str, Any]:
    """``val_accuracy: {...}`` → ``val_accuracy_background``, … (in :data:`CSV_FIELDS`' order)."""
    out: dict[str, Any] = {}
    for name in RESULT_FIELDS:
        if name.endswith("_accuracy"):
            out.update({f"{name}_{c}": (row[name] or {}).get(c) for c in CLASSES})
        else:
            out[name] = row[name]
    return out


def as_csv(rows: list[dict[str, Any]]) -> str:
    """A header, then one line per run; an absent value is an empty field."""
    text = io.StringIO()
    writer = csv.DictWriter(text, fieldnames=CSV_FIELDS, lineterminator="\n")
    writer.writeheader()
    writer.writerows({k: "" if v is None else v for k, v in flat(row).items()} for row in rows)
    return text.getvalue()


TABLE_COLUMNS: tuple[tuple[str, Callable[[dict[str, Any]], str]], ...] = (
    ("run", lambda r: str(r["run"])),
    ("mult", lambda r: f"{r['multiplier']:g}"),
    ("threshold MFlops", lambda r: f"{r['flops_threshold'] / 1e6:.2f}"),
    ("MFlops", lambda r: f"{r['flops'] / 1e6:.3f}"),
    ("params", lambda r: str(r["params"])),
    ("latency s", lambda r: f"{r['predicted_latency_s']:.3f}"),
    ("peak RAM KiB", lambda r: f"{r['peak_ram_bytes'] / 1024:.1f}"),
    ("flash KiB", lambda r: f"{r['flash_bytes'] / 1024:.1f}"),
    ("fits", lambda r: "yes" if r["fits_device"] else "no"),
    ("val bg/grasp/dont/mean", lambda r: _four(r["val_accuracy"])),
    ("test bg/grasp/dont/mean", lambda r: _four(r["test_accuracy"])),
    ("TFLM arena KiB fp32/int8", lambda r: _kib_pair(r["fp32_arena_bytes"], r["int8_arena_bytes"])),
    ("int8 test bg/grasp/dont/mean", lambda r: _four(r["int8_test_accuracy"])),
    ("genome", lambda r: str(r["genome"])),
)


def _kib_pair(fp32: int | None, int8: int | None) -> str:
    if fp32 is None or int8 is None:
        return "-"
    return f"{fp32 / 1024:.1f}/{int8 / 1024:.1f}"


def _four(acc: dict[str, float | None] | None) -> str:
    if not acc:
        return "-"
    return " ".join("-" if acc.get(k) is None else f"{acc[k]:.3f}" for k in CLASSES)


def as_table(rows: list[dict[str, Any]]) -> str:
    """Aligned columns: numbers to the right, the genome (last, the widest) to the left."""
    header = [name for name, _ in TABLE_COLUMNS]
    cells = []
    for row in rows:
        if row["candidate"] is None:
            cells.append([str(row["run"]), f"{row['multiplier']:g}", f"{row['flops_threshold'] / 1e6:.2f}",
                          *["-"] * (len(TABLE_COLUMNS) - 4), f"(no result: run {row['run_status']})"])
        else:
            cells.append([cell(row) for _, cell in TABLE_COLUMNS])
    widths = [max(len(line[i]) for line in [header, *cells]) for i in range(len(header))]
    last = len(header) - 1
    lines = ["  ".join(text.ljust(widths[i]) if i == last else text.rjust(widths[i]) for i, text in enumerate(line))
             for line in [header, *cells]]
    return "\n".join(line.rstrip() for line in lines) + "\n"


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
