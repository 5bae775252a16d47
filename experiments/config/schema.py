"""Pydantic validation that reports errors as project exceptions.

:func:`validate` runs a pydantic model on data read from YAML and turns the first
:class:`pydantic.ValidationError` into :class:`~ckik_qp.exceptions.InvalidInput`
whose field is the key path (``cases[1].start``), whose value is the offending
input and whose expectation is pydantic's message.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Annotated, Any, TypeVar

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from ckik_qp.exceptions import InvalidInput, UnknownName

M = TypeVar("M", bound=BaseModel)

#: A finite float (``.nan`` / ``.inf`` in YAML are refused); ints are accepted.
Real = Annotated[float, Field(allow_inf_nan=False)]


class StrictModel(BaseModel):
    """Base of every file schema: unknown keys are errors, no string-to-number coercion."""

    model_config = ConfigDict(extra="forbid", strict=True, frozen=True)


def key_path(loc: Sequence[Any], root: str = "", data: Any = None) -> str:
    """Format a pydantic location as ``a.b[0].c`` (prefixed by ``root``).

    pydantic inserts labels of union branches and discriminator tags into the
    location (``path.line.speed``); with ``data`` given, only the parts that are
    real keys or indices of the input are kept, so the path is the one the user
    wrote. Without ``data``, the usual branch labels are dropped by name.
    """
    out = root
    node = data
    for i, part in enumerate(loc):
        if data is not None:
            is_key = (isinstance(part, int) and isinstance(node, list) and 0 <= part < len(node)) or (
                isinstance(part, str) and isinstance(node, Mapping) and part in node
            )
            # The last part may name a missing or unknown key of a mapping.
            if not is_key and not (i == len(loc) - 1 and isinstance(node, Mapping)):
                continue  # a union-branch label or discriminator tag
            if is_key:
                node = node[part]
        elif isinstance(part, str) and (
            part.startswith(("function-", "union[", "list[", "dict["))
            or part in ("str", "float", "int", "bool", "list", "dict")
        ):
            continue
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += f".{part}" if out else str(part)
    return out or "<document>"


def validate(model: type[M], data: Any, root: str = "") -> M:
    """Validate ``data`` against ``model``; raise :class:`InvalidInput` on the first error."""
    if not isinstance(data, Mapping):
        raise InvalidInput(root or "<document>", data, f"a mapping with keys {sorted(model.model_fields)}")
    try:
        return model.model_validate(data)
    except ValidationError as e:
        errors = e.errors()
        # Prefer the deepest location (unions report several), and a misspelt key over
        # the "missing" error the same typo causes.
        err = max(errors, key=lambda d: (len(d["loc"]), d["type"] == "extra_forbidden"))
        path = key_path(err["loc"], root, data)
        if err["type"] == "extra_forbidden":
            parent = _model_at(model, [p for p in err["loc"][:-1] if isinstance(p, str)])
            raise UnknownName(path, err["loc"][-1], sorted(parent.model_fields), "unknown key") from None
        if err["type"] == "missing":
            raise InvalidInput(path, None, "this required key") from None
        raise InvalidInput(path, err.get("input"), err["msg"][0].lower() + err["msg"][1:]) from None


def _model_at(model: type[BaseModel], keys: list[str]) -> type[BaseModel]:
    current: type[BaseModel] = model
    for k in keys:
        field = current.model_fields.get(k)
        ann = getattr(field, "annotation", None)
        for cand in _classes_in(ann):
            if isinstance(cand, type) and issubclass(cand, BaseModel):
                current = cand
                break
    return current


def _classes_in(ann: Any) -> list[Any]:
    args = getattr(ann, "__args__", None)
    if not args:
        return [ann]
    out = []
    for a in args:
        out += _classes_in(a)
    return out


def known_keys(field: str, data: Mapping[str, Any], valid: Sequence[str]) -> None:
    """Raise :class:`UnknownName` for the first key of ``data`` not in ``valid``."""
    for key in data:
        if key not in valid:
            raise UnknownName(f"{field}.{key}", key, sorted(valid), "unknown key")
