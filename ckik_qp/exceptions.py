"""Project exceptions.

Every error that a user can cause (bad robot description, bad settings, unknown
strategy or backend, a QP the backend could not solve) is raised as a subclass of
:class:`CkikError`, so callers and the CLI can catch one type and print one line.
"""

from __future__ import annotations

from typing import Any


def printable(text: str) -> str:
    """``text`` with every non-printable character (a newline, an escape) written as its Python escape.

    Field names come from the user's files (a YAML key may be ``"\\n"``); the
    message must stay one line and must not send control sequences to a terminal.
    """
    if text.isprintable():
        return text
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)


class CkikError(Exception):
    """Base class of every exception raised on purpose by ckik-qp."""


class InvalidInput(CkikError, ValueError):
    """A value given to a constructor, a config file or the CLI is not valid.

    The message always names the field, quotes the bad value and says what was
    expected.

    Attributes:
        field: Dotted path of the offending field (``"segments[1].length"``).
        value: The offending value, as received.
        expected: Human-readable description of what is accepted.
    """

    def __init__(self, field: str, value: Any, expected: str) -> None:
        self.field = field
        self.value = value
        self.expected = expected
        super().__init__(f"{printable(field)}: got {_short_repr(value)}, expected {expected}")


class UnknownName(InvalidInput, KeyError):
    """A name (strategy, backend, preset, parameter) is not among the valid ones."""

    def __init__(self, field: str, value: Any, valid: list[str] | tuple[str, ...], hint: str = "") -> None:
        self.valid = tuple(valid)
        expected = "one of " + ", ".join(repr(v) for v in self.valid) if self.valid else "nothing (none available)"
        if hint:
            expected += f" ({hint})"
        super().__init__(field, value, expected)

    def __str__(self) -> str:  # KeyError would otherwise quote the message
        return Exception.__str__(self)


class QPError(CkikError):
    """A QP backend did not return a usable solution.

    Attributes:
        backend: Name of the backend that failed.
        status: The backend's own status string.
        problem: The problem that was handed to the backend (for inspection).
    """

    def __init__(self, backend: str, status: str, problem: Any = None, detail: str = "") -> None:
        self.backend = backend
        self.status = status
        self.problem = problem
        msg = f"QP backend {backend!r} failed with status {status!r}"
        if detail:
            msg += f": {detail}"
        super().__init__(msg)

    @property
    def record_status(self) -> str:
        """The status text a run that ends on this error records: ``"backend: status"``."""
        return f"{self.backend}: {self.status}"


class StepFailed(QPError):
    """A strategy's compiled step reported a failure (a negative status), raised by the default ``compute``.

    Attributes:
        backend: The strategy's name.
        status: The step's status text, as the compiled loop records it.
    """

    def __init__(self, strategy: str, status: str) -> None:
        super().__init__(strategy, status)

    @property
    def record_status(self) -> str:
        """The step's status text itself (what the compiled loop records for the same failure)."""
        return self.status


def _short_repr(value: Any, limit: int = 80) -> str:
    if hasattr(value, "tolist"):  # numpy scalars and arrays read as plain Python values
        value = value.tolist()
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


class MissingExtra(CkikError, ImportError):
    """A feature needs a package of an optional extra that is not installed.

    Attributes:
        feature: What the user asked for (``"Dask sweeps"``, ``"figures"``).
        package: The missing importable package.
        extra: The ``ckik-qp`` extra that installs it.
    """

    def __init__(self, feature: str, package: str, extra: str) -> None:
        self.feature, self.package, self.extra = feature, package, extra
        super().__init__(
            f"{feature} need the package {package!r}, which is not installed: pip install 'ckik-qp[{extra}]'"
        )
