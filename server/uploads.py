"""A ``multipart/form-data`` body read as it streams in: small text fields, and one file written to disk.

``POST /datasets`` sends ``name``, ``kind`` and ``archive``. :class:`FormReader` is fed the
body chunk by chunk (by the route, in the threadpool) and writes the file part straight
into the file it was given, counting its bytes: past ``max_file_bytes`` it stops with
:class:`FileTooLarge`, so the archive is never held in memory nor written past the limit.
A field that is not expected, given twice or too long, or a body that is not well-formed
multipart, is a :class:`FormError` naming the field.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import IO, TYPE_CHECKING

from python_multipart.exceptions import FormParserError
from python_multipart.multipart import MultipartParser, parse_options_header

if TYPE_CHECKING:
    from python_multipart.multipart import MultipartCallbacks

MAX_FIELD_BYTES = 1024
MAX_PARTS = 8
FORM_OVERHEAD_BYTES = 64 * 1024
"""What a request may carry beyond its file: boundaries, part headers and text fields."""


class FormError(ValueError):
    """A form the route cannot take; ``errors`` are ``(loc, message)`` pairs, ``loc`` naming the field."""

    def __init__(self, errors: list[tuple[tuple[str | int, ...], str]]) -> None:
        self.errors = errors
        super().__init__("; ".join(message for _, message in errors))


def form_error(field: str | None, message: str) -> FormError:
    return FormError([(("body",) if field is None else ("body", field), message)])


class FileTooLarge(Exception):
    """The file part passed ``max_file_bytes``."""


class FormReader:
    """Parses one multipart body: text ``fields``, and ``file_field`` written to ``file_path``.

    ``before_file`` is called with the text fields received so far when the file part
    starts (it may refuse the request before the file is read).
    """

    def __init__(
        self, content_type: str, *, fields: tuple[str, ...], file_field: str, file_path: Path, max_file_bytes: int,
        before_file: Callable[[dict[str, str]], None] | None = None,
    ) -> None:
        kind, params = parse_options_header(content_type)
        if kind != b"multipart/form-data" or not params.get(b"boundary"):
            expected = ", ".join((*fields, file_field))
            raise form_error(None, f"expected a multipart/form-data body with the fields {expected} "
                                   f"(got Content-Type {content_type[:80]!r})")
        self.allowed = (*fields, file_field)
        self.text_fields = fields
        self.file_field = file_field
        self.file_path = file_path
        self.max_file_bytes = max_file_bytes
        self.before_file = before_file
        self.fields: dict[str, str] = {}
        self.file_bytes = 0
        self.file_name: str | None = None
        self._seen: set[str] = set()
        self._parts = 0
        self._header = self._value = b""
        self._disposition = b""
        self._current: str | None = None
        self._buffer = bytearray()
        self._file: IO[bytes] | None = None
        self._ended = False
        callbacks: MultipartCallbacks = {
            "on_part_begin": self._on_part_begin, "on_part_data": self._on_part_data,
            "on_part_end": self._on_part_end, "on_header_field": self._on_header_field,
            "on_header_value": self._on_header_value, "on_header_end": self._on_header_end,
            "on_headers_finished": self._on_headers_finished, "on_end": self._on_end,
        }
        try:
            self._parser = MultipartParser(params[b"boundary"], callbacks)
        except FormParserError as exc:
            raise form_error(None, f"not a valid multipart/form-data body ({exc})") from None

    def feed(self, chunk: bytes) -> None:
        try:
            self._parser.write(chunk)
        except FormParserError as exc:
            self.close()
            raise form_error(None, f"not a valid multipart/form-data body ({exc})") from None
        except BaseException:
            self.close()
            raise

    def finish(self) -> dict[str, str]:
        """The text fields, once the whole body was read; :class:`FormError` naming every missing field."""
        self.close()
        try:
            self._parser.finalize()
        except FormParserError as exc:
            raise form_error(None, f"not a valid multipart/form-data body ({exc})") from None
        if not self._ended:
            raise form_error(None, "the multipart/form-data body ended before its closing boundary")
        missing = [name for name in self.allowed if name not in self._seen]
        if missing:
            raise FormError([(("body", name), "field required") for name in missing])
        return dict(self.fields)

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None

    # -- parser callbacks ---------------------------------------------------------------------
    def _on_part_begin(self) -> None:
        self._parts += 1
        if self._parts > MAX_PARTS:
            raise form_error(None, f"more than {MAX_PARTS} parts (expected the fields {', '.join(self.allowed)})")
        self._disposition = b""
        self._current = None
        self._buffer = bytearray()

    def _on_header_field(self, data: bytes, start: int, end: int) -> None:
        self._header += data[start:end]

    def _on_header_value(self, data: bytes, start: int, end: int) -> None:
        self._value += data[start:end]

    def _on_header_end(self) -> None:
        if self._header.lower() == b"content-disposition":
            self._disposition = self._value
        self._header = self._value = b""

    def _on_headers_finished(self) -> None:
        _, options = parse_options_header(self._disposition)
        try:
            name = options[b"name"].decode("utf-8")
        except (KeyError, UnicodeDecodeError):
            raise form_error(None, 'a part has no Content-Disposition name (expected form-data; name="...")') from None
        if name not in self.allowed:
            raise form_error(name[:64], f"unknown field (expected {', '.join(self.allowed)})")
        if name in self._seen:
            raise form_error(name, "given twice")
        self._seen.add(name)
        self._current = name
        if name == self.file_field:
            if self.before_file is not None:
                self.before_file(dict(self.fields))
            self.file_name = options.get(b"filename", b"").decode("utf-8", "replace") or None
            self._file = self.file_path.open("wb")

    def _on_part_data(self, data: bytes, start: int, end: int) -> None:
        if self._current == self.file_field:
            self.file_bytes += end - start
            if self.file_bytes > self.max_file_bytes:
                raise FileTooLarge
            assert self._file is not None
            self._file.write(data[start:end])
            return
        self._buffer += data[start:end]
        if len(self._buffer) > MAX_FIELD_BYTES:
            raise form_error(self._current, f"longer than {MAX_FIELD_BYTES} bytes")

    def _on_part_end(self) -> None:
        if self._current == self.file_field:
            self.close()
        elif self._current is not None:
            try:
                self.fields[self._current] = self._buffer.decode("utf-8")
            except UnicodeDecodeError:
                raise form_error(self._current, "not UTF-8 text") from None

    def _on_end(self) -> None:
        self._ended = True
