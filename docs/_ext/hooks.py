"""mkdocs hooks of the documentation site (``hooks:`` in ``mkdocs.yml``).

``docs/api/ckik_qp.md`` holds the marker ``<!-- ckik_qp names -->``; this hook
replaces it with a table of every name ``import ckik_qp`` provides (the
``_WHERE`` mapping of ``ckik_qp/__init__.py``), each linked to its definition on
the API page of its module, with the first line of its docstring. The table
cannot fall behind the package: a new name appears on the next build, and a name
whose module has no API page is a broken link, which ``mkdocs build --strict``
reports.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path
from typing import Any

import griffe

MARKER = "<!-- ckik_qp names -->"
_ROLE = re.compile(r":[a-z]+:`~?([^`]+)`")
ROOT = Path(__file__).resolve().parents[2]


def public_names(root: Path = ROOT) -> dict[str, str]:
    """``name -> defining module`` of the top-level ``ckik_qp`` names, read from its source."""
    tree = ast.parse((root / "ckik_qp" / "__init__.py").read_text(encoding="utf-8"))
    for node in tree.body:
        if isinstance(node, ast.AnnAssign | ast.Assign):
            targets = [node.target] if isinstance(node, ast.AnnAssign) else node.targets
            if any(isinstance(t, ast.Name) and t.id == "_WHERE" for t in targets) and node.value is not None:
                where = ast.literal_eval(node.value)
                return {str(k): str(v) for k, v in where.items()}
    raise RuntimeError("ckik_qp/__init__.py has no _WHERE mapping")


def names_table(root: Path = ROOT) -> str:
    """The Markdown table that replaces :data:`MARKER`."""
    package = griffe.load("ckik_qp", search_paths=[str(root)], resolve_aliases=False)
    rows = ["| name | defined in | summary |", "|---|---|---|"]
    for name, module in sorted(public_names(root).items(), key=lambda item: (item[1], item[0].lower())):
        obj = package[module.removeprefix("ckik_qp.")][name]
        summary = obj.docstring.value.split("\n", 1)[0].strip() if obj.docstring else ""
        summary = _ROLE.sub(r"`\1`", summary.replace("|", "\\|"))
        rows.append(f"| [`{name}`][{module}.{name}] | [`{module}`][{module}] | {summary} |")
    return "\n".join(rows)


def on_page_markdown(markdown: str, page: Any, **kwargs: Any) -> str:
    """Fill the table of top-level names into ``api/ckik_qp.md``."""
    if MARKER in markdown:
        markdown = markdown.replace(MARKER, names_table())
    return markdown
