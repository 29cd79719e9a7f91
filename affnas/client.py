"""A small typed client of the HTTP API (CONTRACT §4), for ``affnas submit|status|results|front|cancel|report``.

It speaks only HTTP (``httpx``), so it works against a remote server: no database, no
server code. Answers are checked against the few fields the commands read
(:class:`Search` and the types under it; the server's other fields are dropped), so a
server that answers something else is reported as such, never with a traceback.

Every failure is an :class:`ApiError` whose message says what to do about it. Its exit
status follows the project's rule: 2 for what the user can correct (a refused field, a
refused key, an unknown search, a URL where no server answers), 1 for the server's own
failures (5xx, an answer that is not the API's).
"""

from __future__ import annotations

import json
from types import TracebackType
from typing import Any, NotRequired, TypeVar
from urllib.parse import urlsplit

import httpx
from pydantic import TypeAdapter, ValidationError
from typing_extensions import TypedDict

from affnas.errors import CommandError

DEFAULT_URL = "http://127.0.0.1:8000"
"""Where ``affnas serve`` listens by default."""
API_PREFIX = "/api/v1"
OPENAPI_PATH = "/openapi.json"
"""Where the server describes its API (outside the prefix, no key needed)."""
DEFAULT_TIMEOUT_S = 30.0
"""Connect, read and write timeout of one request, seconds."""
MAX_DETAIL_CHARS = 300
"""A non-JSON error answer (a proxy's HTML page, say) is quoted up to this many characters."""


class ApiError(CommandError):
    """The API refused a request, or could not be reached: a one-line (or one-per-field) message."""

    exit_status = 2


class ServerError(ApiError):
    """The server failed (5xx) or answered something that is not the API's: not the user's input."""

    exit_status = 1


# -- the answers, as far as the commands read them -----------------------------------------
class Accuracy(TypedDict):
    """Per-class pixel accuracy (validation or test split); null for a class the split holds no pixel of."""

    background: float | None
    grasp: float | None
    dont_grasp: float | None
    mean: float | None


class Candidate(TypedDict):
    id: int
    canonical: str
    hash: str
    status: str
    flops: int
    params: int
    predicted_latency_s: float
    peak_ram_bytes: int
    flash_bytes: int
    fits_device: bool
    val_accuracy: Accuracy | None


class MeasuredFigures(TypedDict):
    arena_bytes: int
    flash_bytes: int


class Measured(TypedDict):
    fp32: MeasuredFigures
    int8: MeasuredFigures


class Contradiction(TypedDict):
    """A measured figure of the delivered file and the predicted one on different sides of the device's limit."""

    constraint: str
    measured_bytes: int
    predicted_bytes: int
    limit_bytes: int
    message: str


class Deliverable(TypedDict):
    """The final model's file at the search's precision: its fit on the measured figures (None: not measured)."""

    precision: str
    artifact: str
    fits_device: bool | None
    arena_bytes: int | None
    flash_bytes: int | None
    contradictions: list[Contradiction]


class Final(TypedDict):
    id: NotRequired[int]  # a server older than several final models per run leaves it out
    status: str
    candidate: int
    metrics: dict[str, Any] | None
    measured: NotRequired[Measured | None]  # the document gives it a default: an answer may leave it out
    fits_device: NotRequired[dict[str, bool] | None]
    deliverable: NotRequired[Deliverable]  # a server older than deliverables leaves it out
    error: str | None


class Run(TypedDict):
    id: int
    multiplier: float
    flops_threshold: int
    status: str
    generation: int
    best: Candidate | None
    candidate_counts: dict[str, int]
    final: Final | None
    finals: NotRequired[list[Final]]  # every final model of the run (a pareto run's several), best-ranked first
    error: str | None


class SearchProgress(TypedDict):
    children_done: int
    children_planned: int
    finals_done: int
    finals_planned: int


class Search(TypedDict):
    id: int
    status: str
    status_reason: str | None
    dataset: str
    device: str
    flops_multipliers: list[float]
    generations: int
    children: int
    epochs: int
    seed: int
    base_flops: int
    precision: str
    constraints: list[str]
    objective: NotRequired[str]  # a server older than objectives leaves it out: threshold
    final_front: NotRequired[int | None]
    simulated: NotRequired[bool]  # a server older than the simulated trainer leaves it out: every result is real
    progress: SearchProgress
    runs: list[Run]


class FrontMember(Candidate):
    """A non-dominated trained candidate of a pareto search, with its rank and final model."""

    penalty: float | None
    predicted_arena_bytes: int | None
    rank_position: int
    final: Final | None


class HypervolumeAt(TypedDict):
    generation: int
    hypervolume: float


class Front(TypedDict):
    """``GET /searches/{id}/front``."""

    search_id: int
    objectives: list[str]
    reference_point: dict[str, float | int]
    ideal_point: dict[str, float | int]
    members: list[FrontMember]
    hypervolume: list[HypervolumeAt]


T = TypeVar("T")
_SEARCH = TypeAdapter(Search)
_FRONT = TypeAdapter(Front)


# -- configuration -------------------------------------------------------------------------
def normalise_url(url: str) -> str:
    """``url`` without a trailing ``/`` or ``/api/v1``; an :class:`ApiError` naming ``--url`` unless http(s)."""
    parts = urlsplit(url.strip())
    if parts.scheme not in ("http", "https") or not parts.hostname:
        raise ApiError(f"--url/AFFNAS_URL: {url!r} is not an http:// or https:// URL (e.g. {DEFAULT_URL})")
    base = url.strip().rstrip("/")
    return base.removesuffix(API_PREFIX).rstrip("/")


def check_key(key: str | None) -> str:
    """The API key, or an :class:`ApiError` saying how to give one."""
    if key is None or not key.strip():
        raise ApiError("no API key: give --key KEY or set AFFNAS_KEY (`affnas team create NAME` prints one)")
    key = key.strip()
    if not key.isascii() or not key.isprintable() or " " in key:
        raise ApiError("--key/AFFNAS_KEY: an API key is printable ASCII without spaces")
    return key


# -- error answers -------------------------------------------------------------------------
def _field(loc: list[Any]) -> str:
    """``["body", "flops_multipliers", 0]`` → ``flops_multipliers.0`` (where the value was sent is implied)."""
    parts = [str(p) for p in loc]
    if parts and parts[0] in ("body", "query", "path", "header"):
        parts = parts[1:]
    return ".".join(parts) or "request"


def field_errors(body: Any) -> list[str]:
    """The ``field: message`` lines of a 422 answer (FastAPI's shape, CONTRACT §4)."""
    detail = body.get("detail") if isinstance(body, dict) else None
    if isinstance(detail, str):
        return [detail]
    if not isinstance(detail, list):
        return []
    lines = []
    for error in detail:
        if isinstance(error, dict):
            loc = error.get("loc")
            lines.append(f"{_field(loc if isinstance(loc, list) else [])}: {error.get('msg', '')}")
    return lines


def _detail(response: httpx.Response) -> str:
    try:
        body = response.json()
    except ValueError:
        text = " ".join(response.text.split())
        return text[:MAX_DETAIL_CHARS] + ("…" if len(text) > MAX_DETAIL_CHARS else "") or response.reason_phrase
    if isinstance(body, dict) and isinstance(body.get("detail"), str):
        return str(body["detail"])
    return "; ".join(field_errors(body)) or json.dumps(body)[:MAX_DETAIL_CHARS]


def raise_for_answer(response: httpx.Response, search_id: int | None = None) -> None:
    """Nothing for a 2xx; else the :class:`ApiError` that explains the answer."""
    code = response.status_code
    if code < 300:
        return
    if code == 422:
        lines = field_errors(_json_or_none(response)) or [_detail(response)]
        raise ApiError("the server refused the request:\n  " + "\n  ".join(lines))
    if code in (401, 403):
        raise ApiError(f"the API key was refused ({code}: {_detail(response)}); check --key or AFFNAS_KEY")
    if code == 404 and search_id is not None:
        raise ApiError(f"search {search_id} not found (or it belongs to another team)")
    if code == 404:
        raise ApiError(f"{response.request.url} not found: is this an affnas server?")
    if code == 409:  # the server's own words say it best: "search 7 has already finished (succeeded)"
        raise ApiError(_detail(response))
    if code == 503:
        retry = response.headers.get("Retry-After")
        raise ServerError(f"the server is unavailable (503: {_detail(response)})"
                          + (f"; try again in {retry} s" if retry else ""))
    if code >= 500:
        raise ServerError(f"the server failed ({code}: {_detail(response)})")
    raise ApiError(f"the server refused the request ({code}: {_detail(response)})")


def _json_or_none(response: httpx.Response) -> Any:
    try:
        return response.json()
    except ValueError:
        return None


# -- the client ----------------------------------------------------------------------------
def _send(http: httpx.Client, url: str, timeout_s: float, method: str, path: str, **options: Any) -> httpx.Response:
    """``http``'s answer to ``method path``; an :class:`ApiError` naming the server at ``url`` if none came."""
    try:
        return http.request(method, path, **options)
    except httpx.TimeoutException:
        raise ApiError(f"the affnas server at {url} did not answer within {timeout_s:g} s "
                       "(is --url/AFFNAS_URL right?)") from None
    except httpx.TransportError as exc:
        reason = str(exc) or type(exc).__name__
        raise ApiError(f"cannot reach the affnas server at {url}: {reason} "
                       "(is it running, and is --url/AFFNAS_URL right?)") from None


def openapi_document(url: str, *, timeout_s: float = DEFAULT_TIMEOUT_S,
                     transport: httpx.BaseTransport | None = None) -> dict[str, Any]:
    """``GET /openapi.json`` of the server at ``url`` (no key needed): the API's own description of every request.

    ``affnas submit`` builds its options from it, so they are the fields, defaults and
    choices of the server it talks to, whatever its version.
    """
    base = normalise_url(url)
    with httpx.Client(base_url=base, timeout=timeout_s, transport=transport,
                      headers={"Accept": "application/json", "User-Agent": "affnas-cli"}) as http:
        response = _send(http, base, timeout_s, "GET", OPENAPI_PATH)
    raise_for_answer(response)
    document = _json_or_none(response)
    if not isinstance(document, dict):
        raise ServerError(f"{response.request.url} did not answer an OpenAPI document (is this an affnas server?)")
    return document


class Client:
    """The API at ``url`` (the server's root, e.g. ``http://127.0.0.1:8000``), as the team whose ``key`` it is.

    Use it as a context manager (it holds one connection pool). ``transport`` is httpx's,
    for tests that need one; the default is a real TCP connection.
    """

    def __init__(self, url: str, key: str | None, *, timeout_s: float = DEFAULT_TIMEOUT_S,
                 transport: httpx.BaseTransport | None = None) -> None:
        self.url = normalise_url(url)
        self.timeout_s = timeout_s
        self._http = httpx.Client(
            base_url=self.url + API_PREFIX, timeout=timeout_s, transport=transport,
            headers={"Authorization": f"Bearer {check_key(key)}", "Accept": "application/json",
                     "User-Agent": "affnas-cli"},
        )

    def __enter__(self) -> Client:
        return self

    def __exit__(self, kind: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None) -> None:
        self.close()

    def close(self) -> None:
        self._http.close()

    # -- the routes ---------------------------------------------------------------------------
    def submit(self, body: dict[str, Any]) -> Search:
        """``POST /searches``: the queued search (fields left out of ``body`` take the server's defaults)."""
        return self._parse(self._request("POST", "/searches", json=body), _SEARCH)

    def search(self, search_id: int) -> Search:
        """``GET /searches/{id}``: the search with its runs."""
        return self._parse(self._request("GET", f"/searches/{search_id}", search_id=search_id), _SEARCH)

    def front(self, search_id: int) -> Front:
        """``GET /searches/{id}/front``: a pareto search's front (409, as an :class:`ApiError`, for a threshold one)."""
        return self.front_answer(search_id)[0]

    def front_answer(self, search_id: int) -> tuple[Front, Any]:
        """:meth:`front`, and the whole answer as the server gave it (every field, JSON)."""
        response = self._request("GET", f"/searches/{search_id}/front", search_id=search_id)
        return self._parse(response, _FRONT), response.json()

    def cancel(self, search_id: int) -> Search:
        """``POST /searches/{id}/cancel``: the search after cancelling (409, as an :class:`ApiError`, if finished)."""
        return self._parse(self._request("POST", f"/searches/{search_id}/cancel", search_id=search_id), _SEARCH)

    def report_html(self, search_id: int) -> bytes:
        """``GET /searches/{id}/report.html``: the self-contained HTML report, as the server encoded it."""
        response = self._request("GET", f"/searches/{search_id}/report.html", search_id=search_id,
                                 headers={"Accept": "text/html"})
        if not response.headers.get("content-type", "").startswith("text/html"):
            raise ServerError(f"{response.request.url} did not answer HTML (is this an affnas server?)")
        return response.content

    # -- plumbing -----------------------------------------------------------------------------
    def _request(self, method: str, path: str, *, search_id: int | None = None, json: Any = None,
                 headers: dict[str, str] | None = None) -> httpx.Response:
        response = _send(self._http, self.url, self.timeout_s, method, path, json=json, headers=headers)
        raise_for_answer(response, search_id)
        return response

    def _parse(self, response: httpx.Response, adapter: TypeAdapter[T]) -> T:
        try:
            return adapter.validate_json(response.content)
        except ValidationError as exc:
            first = exc.errors()[0]
            where = ".".join(str(p) for p in first["loc"]) or "answer"
            raise ServerError(f"{response.request.url} answered something else than the API's "
                              f"({where}: {first['msg']}); is this an affnas server of this version?") from None
