"""The errors and warnings otoc raises (no import of the extension here: it raises these)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Dict, Iterable, Mapping, Optional, Sequence, Tuple, Union


@dataclass(frozen=True)
class FieldError:
    """One bad field: where (a JSON pointer into the document) and why."""

    pointer: str
    message: str


class InvalidSpec(ValueError):
    """A document the codec refused, with the codec's pointers and messages.

    ``pointer`` and ``message`` are those of the first bad field, ``errors``
    lists every one found; ``str(e)`` is what the CLI prints after
    ``otoc: invalid input:`` for the same document.
    """

    errors: Tuple[FieldError, ...]
    pointer: str
    message: str

    def __init__(
        self,
        text: str,
        errors: Iterable[Union[FieldError, Sequence[str]]],
    ) -> None:
        self.errors = tuple(e if isinstance(e, FieldError) else FieldError(*e) for e in errors)
        if not self.errors:
            raise ValueError("InvalidSpec needs at least one field error")
        self.pointer = self.errors[0].pointer
        self.message = self.errors[0].message
        super().__init__(text)

    def __reduce__(self) -> Tuple[Any, ...]:  # picklable, e.g. across a process pool
        return (InvalidSpec, (str(self), [(e.pointer, e.message) for e in self.errors]))


class ServiceError(Exception):
    """An answer of otoc-server that is an error: its problem+json (RFC 9457).

    ``status`` (the HTTP status), ``type`` (``urn:otoc:problem:<kind>``),
    ``title``, ``detail``, ``instance``, ``errors`` (the fields it names, as
    :class:`FieldError`; empty when it names none) and ``problem``, the whole
    body (members such as ``job_id`` or ``job_status`` included);
    ``retry_after`` is the ``Retry-After`` header's seconds, or None.
    """

    status: int
    type: str
    title: str
    detail: str
    instance: Optional[str]
    errors: Tuple[FieldError, ...]
    problem: Dict[str, Any]
    retry_after: Optional[float]

    def __init__(
        self, status: int, problem: Mapping[str, Any], retry_after: Optional[float] = None
    ) -> None:
        self.status = status
        self.problem = dict(problem)
        self.type = str(problem.get("type", "about:blank"))
        self.title = str(problem.get("title", ""))
        self.detail = str(problem.get("detail", ""))
        self.instance = problem.get("instance")
        self.errors = _field_errors(problem.get("errors"))
        self.retry_after = retry_after
        Exception.__init__(self, _problem_text(status, self.title, self.detail, self.errors))

    def __reduce__(self) -> Tuple[Any, ...]:
        return (service_error, (self.status, self.problem, self.retry_after))


class ServiceInvalidSpec(ServiceError, InvalidSpec):
    """The service refused a document, naming its bad fields (a 422 validation, or a
    400 for JSON it could not read, such as a number beyond a double's range): both a
    :class:`ServiceError` and an :class:`InvalidSpec`, with ``pointer`` and
    ``message`` of the first bad field, as a local solve would raise."""

    def __init__(
        self, status: int, problem: Mapping[str, Any], retry_after: Optional[float] = None
    ) -> None:
        ServiceError.__init__(self, status, problem, retry_after)
        self.pointer = self.errors[0].pointer
        self.message = self.errors[0].message


def _field_errors(errors: Any) -> Tuple[FieldError, ...]:
    if not isinstance(errors, list):
        return ()
    return tuple(
        FieldError(str(e.get("pointer", "")), str(e.get("message", "")))
        for e in errors
        if isinstance(e, Mapping)
    )


def _problem_text(status: int, title: str, detail: str, errors: Sequence[FieldError]) -> str:
    text = f"{status} {title}" + (f": {detail}" if detail else "")
    for e in errors:
        if e.message != detail:
            text += f"\n  {e.pointer or '(document)'}: {e.message}"
    return text


def service_error(
    status: int, problem: Mapping[str, Any], retry_after: Optional[float] = None
) -> ServiceError:
    """The exception for a problem the service answered: :class:`ServiceInvalidSpec`
    when it names fields, else :class:`ServiceError`."""
    cls = ServiceInvalidSpec if _field_errors(problem.get("errors")) else ServiceError
    return cls(status, problem, retry_after)


class SolveWarning(UserWarning):
    """A remark of a solve or simulation's result (its ``warnings``), issued as a warning too."""
