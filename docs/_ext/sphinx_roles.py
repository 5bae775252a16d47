"""Griffe extension for the documentation site: the project's reST markup, rendered as Markdown.

The docstrings of ``ckik_qp``, ``solvers`` and ``experiments`` use Google-style
sections with a few reStructuredText constructs inside them. mkdocstrings renders
Markdown, so before a docstring is parsed this extension rewrites:

* cross-reference roles (``:func:`solve```, ``:class:`~ckik_qp.ik.strategy.Step```,
  ``:mod:`.kernels```): resolved like Sphinx does (``~`` shows the last component,
  a leading ``.`` is relative to the current package, a bare name is looked up in
  the object's scope), then written as an *optional* autorefs link: a link when the
  target is rendered on the site, plain code otherwise (private helpers, modules
  without an API page, other libraries). A target inside the project that does not
  exist is a warning, so ``mkdocs build --strict`` fails on a stale reference (a
  target in another project package is checked once that package is loaded:
  ``preload_modules`` in ``mkdocs.yml`` loads all three);
* ``:math:`x``` as inline code, and ``.. math::`` blocks as code blocks;
* a paragraph ending in ``::`` (a reST literal block) as one ending in ``:``;
* reST simple tables (``====  ====`` borders) as preformatted text;
* list items whose continuation lines are indented as in reST (by the marker's
  width), with the 4 spaces Markdown needs;
* a ``#:`` comment above an attribute, or after it on its line (the Sphinx form of
  an attribute's docstring, which griffe does not read), as its docstring.

This file is part of the site's build only (``mkdocs.yml``); the packages do not
import it.
"""

from __future__ import annotations

import builtins
import logging
import re
from collections.abc import Callable, Iterator
from typing import Any

from griffe import Docstring, Extension, GriffeLoader, Module, NameResolutionError, Object

#: Packages whose missing targets are reported: every other target is external.
PROJECT = ("ckik_qp", "solvers", "experiments")

# A logger under "mkdocs" so that its warnings count for `mkdocs build --strict`.
_log = logging.getLogger("mkdocs.plugins.sphinx_roles")

_ROLE = re.compile(r":(?:py:)?(mod|class|func|meth|attr|data|exc|obj|const):`(~?)([^`<>]+?)`")
_MATH = re.compile(r":math:`([^`]+)`")
_MATH_DIRECTIVE = re.compile(r"^(?P<indent>\s*)\.\. math::[ \t]*(?P<inline>.*)$")
_DOC_COMMENT = re.compile(r"^\s*#: ?(.*)$")
_TRAILING_DOC_COMMENT = re.compile(r"\S.*?\s#: ?(.*)$")
_LIST_ITEM = re.compile(r"^\s*(?:\d+\.|[*+-])\s+\S")
_TABLE_BORDER = re.compile(r"^\s*=+(\s+=+)+\s*$")


class SphinxRoles(Extension):
    """Rewrite every docstring of a package once the package is loaded."""

    def __init__(self) -> None:
        super().__init__()
        #: References into project packages not loaded yet, ``(where, target, path)``: checked later.
        self.pending: list[tuple[str, str, str]] = []
        #: ``(where, target)`` already reported (a package loaded twice is rewritten twice).
        self.reported: set[tuple[str, str]] = set()

    def on_package(self, *, pkg: Module, loader: GriffeLoader, **kwargs: Any) -> None:
        """Rewrite the docstrings of ``pkg`` and of every object defined in it."""
        for obj in _objects(pkg):
            if obj.docstring is None and obj.is_attribute and (comment := _doc_comment(obj)):
                obj.docstring = Docstring(comment, lineno=obj.lineno, parent=obj)
            if obj.docstring is not None:
                obj.docstring.value = convert(obj.docstring.value, obj, loader, self)
        waiting = []
        for where, target, path in self.pending:
            if path.split(".", 1)[0] not in loader.modules_collection.members:
                waiting.append((where, target, path))
            elif not _exists(path, loader):
                self.unresolved(where, target)
        self.pending[:] = waiting

    def unresolved(self, where: str, target: str) -> None:
        """Report, once, that the docstring of ``where`` names ``target``, which does not exist."""
        if (where, target) not in self.reported:
            self.reported.add((where, target))
            _log.warning("%s: cross-reference to %r does not resolve", where, target)


def _objects(obj: Object) -> Iterator[Object]:
    yield obj
    for member in obj.members.values():
        if not member.is_alias:
            yield from _objects(member)  # type: ignore[arg-type]


def _doc_comment(attr: Object) -> str | None:
    """The ``#:`` comment documenting ``attr``: at the end of its line, or the lines just above it."""
    try:
        lines = attr.lines_collection[attr.filepath]  # type: ignore[index]
    except (KeyError, TypeError, ValueError):
        return None
    if attr.lineno is None or attr.lineno > len(lines):
        return None
    if m := _TRAILING_DOC_COMMENT.search(lines[attr.lineno - 1]):
        return m[1].strip()
    comment: list[str] = []
    i = attr.lineno - 2
    while i >= 0 and (m := _DOC_COMMENT.match(lines[i])):
        comment.insert(0, m[1])
        i -= 1
    return "\n".join(comment) or None


def convert(text: str, obj: Object, loader: GriffeLoader, ext: SphinxRoles) -> str:
    """The Markdown form of one docstring of ``obj``."""

    def prose(line: str) -> str:
        line = _MATH.sub(lambda m: f"``{m[1]}``", line)
        return _ROLE.sub(lambda m: _reference(m[3].strip(), bool(m[2]), obj, loader, ext), line)

    return _blocks(text, prose)


def _table_cell_text(line: str) -> str:
    """A line of a reST table as plain text: roles and ``code`` unwrapped, every column where it was."""
    markup = re.compile(rf"{_ROLE.pattern}|``([^`]+)``")
    pos = 0
    while m := markup.search(line, pos):
        text = m[4] if m[4] is not None else m[3].rsplit(".", 1)[-1] if m[2] else m[3]
        rest = line[m.end() :]
        gap = re.search(r"\s{2,}", rest)  # the gap before the next column keeps that column in place
        if gap:
            rest = rest[: gap.start()] + " " * (len(m[0]) - len(text)) + rest[gap.start() :]
        line = line[: m.start()] + text + rest
        pos = m.start() + len(text)
    return line.rstrip()


def _reference(target: str, short: bool, obj: Object, loader: GriffeLoader, ext: SphinxRoles) -> str:
    display = target.rsplit(".", 1)[-1] if short else target.lstrip(".")
    path = _resolve(target, obj, loader)
    if path is None:
        ext.unresolved(obj.path, target)
        return f"`{display}`"
    top = path.split(".", 1)[0]
    if top not in PROJECT:
        return f"`{display}`"
    if top not in loader.modules_collection.members:
        ext.pending.append((obj.path, target, path))
    return f'<autoref identifier="{path}" optional><code>{display}</code></autoref>'


def _resolve(target: str, obj: Object, loader: GriffeLoader) -> str | None:
    """The full path ``target`` names in the scope of ``obj``, or ``None`` if it names nothing."""
    if target.startswith("."):  # relative to the current package, then to its parents
        module = obj.module
        base = module.path if module.is_init_module or module.parent is None else module.parent.path
        relative = target.lstrip(".")
        while base:
            if _exists(f"{base}.{relative}", loader):
                return f"{base}.{relative}"
            base = base.rpartition(".")[0]
        return None
    first, _, rest = target.partition(".")
    if first in PROJECT:  # an absolute path into the project, checked once its package is loaded
        return target if _exists(target, loader) or first not in loader.modules_collection.members else None
    try:
        path: str | None = obj.resolve(first)  # a name in the scope of obj (members, imports, parents)
    except NameResolutionError:
        path = None
    if path is not None:
        full = f"{path}.{rest}" if rest else path
        if full.split(".", 1)[0] not in loader.modules_collection.members or _exists(full, loader):
            return full
    elif hasattr(builtins, first):
        return f"builtins.{target}"
    # "qpsolvers.solve_problem", "daqp.Model.update": a path into another library, not checked
    return target if rest and first.islower() else None


def _exists(path: str, loader: GriffeLoader) -> bool:
    try:
        loader.modules_collection[path]
    except Exception:  # KeyError, or an alias that does not resolve
        return False
    return True


def _lists(lines: list[str]) -> list[str]:
    """Lines with the content of every list item indented by 4 past its marker, as Markdown wants.

    reST indents a continuation by the marker's width (3 for ``1. ``, 2 for ``* ``);
    Python-Markdown needs 4, or a paragraph or block after a blank line leaves the list.
    """
    out: list[str] = []
    items: list[list[int]] = []  # open items: [indent of the marker, shift of their content, blank seen]
    literal = -1  # indent of the line that opened a literal block ("...::", ".. math::"), or -1
    for line in lines:
        if not line.strip():
            out.append(line)
            for item in items:
                item[2] = 1
            continue
        indent = len(line) - len(line.lstrip())
        if literal >= 0 and indent > literal:  # inside a literal block: moved with its item, never parsed
            out.append(" " * sum(item[1] for item in items) + line)
            continue
        literal = indent if line.rstrip().endswith("::") else -1
        loose = False
        while items and indent <= items[-1][0]:
            loose = bool(items.pop()[2])
        m = _LIST_ITEM.match(line)
        if m and loose and out and out[-1].strip():
            out.append("")  # the item before held a block: Markdown needs the blank line to end it
        out.append(" " * sum(item[1] for item in items) + line)
        if m:
            items.append([indent, max(0, 4 - (m.end() - 1 - indent)), 0])
    return out


def _blocks(text: str, prose: Callable[[str], str]) -> str:
    lines = _lists(text.split("\n"))
    out: list[str] = []
    i = 0
    while i < len(lines):
        line = lines[i]
        m = _MATH_DIRECTIVE.match(line)
        if m:
            if m["inline"]:  # `.. math:: expr`: one indented line, a code block
                out += ["", f"{m['indent']}    {m['inline']}"]
            i += 1  # the indented body that follows is a code block already
            continue
        if _TABLE_BORDER.match(line):  # a simple table: up to the border before a blank line
            end = i + 1
            while end < len(lines) and not (
                _TABLE_BORDER.match(lines[end]) and (end + 1 == len(lines) or not lines[end + 1].strip())
            ):
                end += 1
            indent = line[: len(line) - len(line.lstrip())]
            out += [f"{indent}```text", *map(_table_cell_text, lines[i : end + 1]), f"{indent}```"]
            i = end + 1
            continue
        if line.endswith("::") and not line.lstrip().startswith(".."):
            line = line[:-1]  # "Schema::" introduces a literal (indented) block
        out.append(prose(line))
        i += 1
    return "\n".join(out)
