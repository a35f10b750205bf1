"""The errors and warnings otoc raises (no import of the extension here: it raises these)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable, Sequence, Tuple, Union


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

    def __reduce__(self):  # picklable, e.g. across a process pool
        return (InvalidSpec, (str(self), [(e.pointer, e.message) for e in self.errors]))


class SolveWarning(UserWarning):
    """A remark of a solve or simulation's result (its ``warnings``), issued as a warning too."""
