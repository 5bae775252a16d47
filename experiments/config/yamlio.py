"""Reading YAML files with project errors and YAML 1.2 numbers.

PyYAML follows YAML 1.1, where ``1e-6`` (no dot) is a *string*; in a research
config that is always meant as a float. :func:`load_yaml` resolves such
scientific literals as floats. A missing or unreadable file, a syntax error, a
duplicate key or absurdly deep nesting is reported as
:class:`~ckik_qp.exceptions.InvalidInput` naming the file (and the line).
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import yaml

from ckik_qp.exceptions import InvalidInput


class _Loader(yaml.SafeLoader):
    """SafeLoader that also reads ``1e-6``, ``-2E3``, ``+.5e1`` as floats and refuses duplicate keys."""

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
        # YAML requires unique keys; PyYAML would keep the last value silently, so a
        # repeated `damping:` or a second `settings:` block would override the first unseen.
        seen: set[Any] = set()
        for key_node, _ in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge":  # `<<: *base`, merged by the base class
                continue
            key = self.construct_object(key_node, deep=deep)
            try:
                duplicate = key in seen
                seen.add(key)
            except TypeError:  # unhashable: the base class reports it
                continue
            if duplicate:
                raise yaml.constructor.ConstructorError(
                    "while constructing a mapping", node.start_mark, f"found duplicate key {key!r}", key_node.start_mark
                )
        return super().construct_mapping(node, deep=deep)


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(
        r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
        |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
        |\.[0-9_]+(?:[eE][-+]?[0-9]+)?
        |[-+]?\.(?:inf|Inf|INF)
        |\.(?:nan|NaN|NAN))$""",
        re.X,
    ),
    list("-+0123456789."),
)


#: Largest number of values a document may expand to once its aliases are followed. A
#: "billion laughs" document (aliases of aliases) is small on disk but would expand
#: exponentially in validation; a real config has a few thousand values at most.
MAX_EXPANDED_VALUES = 1_000_000


#: Largest YAML document, in bytes. PyYAML parses about 10 000 values a second in
#: pure Python, so a multi-megabyte document would take minutes only to be
#: rejected; the shipped configs are under 2 KB. Bulk data (pairs, recorded paths)
#: belongs in CSV files (``sampler: {kind: file}``).
MAX_DOCUMENT_BYTES = 256 * 1024
#: Control characters a string may contain: tab and line breaks (block scalars).
_ALLOWED_CONTROLS = frozenset("\t\n\r")


def _control_character(text: str) -> str | None:
    """The first control character (C0, DEL or C1) of ``text`` other than tab and line breaks, or ``None``."""
    for ch in text:
        code = ord(ch)
        if (code < 0x20 or 0x7F <= code <= 0x9F) and ch not in _ALLOWED_CONTROLS:
            return ch
    return None


def _check_document(data: Any, source: str) -> int:
    """Check every node of ``data``; return the number of values with every alias expanded.

    The count is memoised per node, so it is linear in the distinct nodes.

    Raises:
        InvalidInput: The document refers to itself, expands beyond
            :data:`MAX_EXPANDED_VALUES`, or a string holds a control character
            (an escape such as ``"\\x1b[31m"`` would reach the terminal).
    """
    sizes: dict[int, int] = {}
    open_nodes: set[int] = set()

    def size(node: Any, where: str) -> int:
        if isinstance(node, str):
            bad = _control_character(node)
            if bad is not None:
                raise InvalidInput(
                    f"{source}, {where}" if where else source,
                    node,
                    f"text without control characters (found U+{ord(bad):04X}; tab and newlines are fine)",
                )
            return 1
        if not isinstance(node, (dict, list)):
            return 1
        key = id(node)
        if key in sizes:
            return sizes[key]
        if key in open_nodes:
            raise InvalidInput(source, "<YAML alias>", "a document without self-referencing aliases")
        open_nodes.add(key)
        if isinstance(node, dict):
            dot = "." if where else ""
            total = 1 + sum(
                size(k, f"{where}{dot}{k} (the key)") + size(v, f"{where}{dot}{k}") for k, v in node.items()
            )
        else:
            total = 1 + sum(size(v, f"{where}[{i}]") for i, v in enumerate(node))
        open_nodes.discard(key)
        if total > MAX_EXPANDED_VALUES:
            raise InvalidInput(
                source,
                "<YAML document>",
                f"a document of at most {MAX_EXPANDED_VALUES} values (aliases expanded)",
            )
        sizes[key] = total
        return total

    return size(data, "")


def parse_yaml(text: str, source: str = "<string>") -> Any:
    """Parse YAML text; syntax errors become :class:`InvalidInput` naming ``source``.

    Raises:
        InvalidInput: A document over :data:`MAX_DOCUMENT_BYTES`, a syntax error, a
            duplicate key, nesting deeper than Python's recursion limit allows, aliases
            that refer to themselves or expand beyond :data:`MAX_EXPANDED_VALUES`
            values, or a string with a control character.
    """
    size = len(text.encode("utf-8", "surrogatepass"))
    if size > MAX_DOCUMENT_BYTES:
        raise InvalidInput(
            source,
            f"<YAML document of {size} bytes>",
            f"a document of at most {MAX_DOCUMENT_BYTES} bytes (put bulk data in a CSV file)",
        )
    try:
        data = yaml.load(text, Loader=_Loader)
        _check_document(data, source)
        return data
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f"{source}:{mark.line + 1}" if mark is not None else source
        problem = getattr(e, "problem", None) or str(e)
        if isinstance(e, yaml.reader.ReaderError):  # a control character; its text spans two lines
            where = f"{source}:{text.count(chr(10), 0, e.position) + 1}"
            code = e.character if isinstance(e.character, int) else ord(e.character)
            problem = f"character #x{code:04x}: {e.reason}"
        problem = " ".join(str(problem).split())  # one line, whatever PyYAML wrote
        raise InvalidInput(where, "<YAML syntax>", f"valid YAML ({problem})") from None
    except RecursionError:  # PyYAML composes recursively
        raise InvalidInput(source, "<YAML nesting>", "YAML nested less deeply (a few hundred levels at most)") from None


def load_yaml(path: str | Path) -> Any:
    """Read and parse a YAML file."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InvalidInput("file", str(p), "an existing YAML file") from None
    except (OSError, UnicodeDecodeError) as e:  # a folder, no permission, not text, ...
        raise InvalidInput("file", str(p), f"a readable UTF-8 YAML file ({type(e).__name__})") from None
    return parse_yaml(text, str(p))
