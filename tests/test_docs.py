"""The Markdown documentation: the paper's citation, and the Python code blocks run.

Pages checked: ``README.md``, every ``docs/**/*.md`` and every ``examples/**/README.md``.

**Citation.** A page that mentions the paper ("the paper", "the paper's", "paper
eq./Sec./Table/Fig.") must cite it in full: the title
"Dimension Reduced Instantaneous Inverse Kinematics for Configuration Variable
Limits of Continuum Manipulators" followed, within a few characters, by "2019" and
"IEEE", as in ``"<title>" (2019, IEEE)``. The citation must come no later than the
first paragraph that mentions the paper (headings are not counted: a title such
as "Strategies beyond the paper" may come before it). Later mentions can say "the
paper" or "paper eq. 11". The module docstrings that introduce the paper
(:data:`CITING_MODULES`) must cite it in full too.

**Code blocks.** Every fenced block whose language is ``python`` (or ``py``) is
executed; blocks in any other language (``sh``, ``yaml``, ``text``, ...) are not.
Python that is not meant to run on its own (it names a placeholder folder, say)
is therefore fenced as ``text``. A block runs in a fresh interpreter
(``python -c``, like code pasted into a session) whose working folder is an empty
temporary folder holding a link ``examples`` to the repository's
``examples/`` (so paths relative to the repository root work), with the
repository on ``PYTHONPATH`` so that this checkout's packages are imported. A
block must use the public API only: importing the test helpers (``tests``) is
refused, since readers do not have them.
"""

from __future__ import annotations

import ast
import os
import re
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

TITLE = "Dimension Reduced Instantaneous Inverse Kinematics for Configuration Variable Limits of Continuum Manipulators"
#: Characters after the title within which "2019" and "IEEE" must appear.
CITATION_WINDOW = 24
MENTION = re.compile(r"\bthe paper\b|\bpaper (?:eq|sec|table|fig)\b", re.IGNORECASE)
#: Modules whose docstring introduces the paper.
CITING_MODULES = ("ckik_qp/__init__.py", "solvers/__init__.py", "solvers/drm.py", "solvers/crmrc.py")
RUN_LANGUAGES = ("python", "py")
FENCE = re.compile(r"^(?P<indent>[ \t]*)(?P<fence>`{3,}|~{3,})[ \t]*(?P<info>[^`\n]*)$")


def markdown_files() -> list[Path]:
    files = [
        ROOT / "README.md",
        *sorted((ROOT / "docs").rglob("*.md")),
        *sorted((ROOT / "examples").rglob("README.md")),
    ]
    return [f for f in files if f.is_file()]


def page_id(path: Path) -> str:
    return path.relative_to(ROOT).as_posix()


def normalise(text: str) -> str:
    """``text`` on one line: Markdown emphasis and quotes removed, runs of whitespace as one space."""
    return re.sub(r"\s+", " ", re.sub(r"[*_\"“”]", "", text))


def cites(text: str) -> bool:
    """Whether ``text`` holds the full citation: the title, then "2019" and "IEEE" right after it."""
    flat = normalise(text)
    start = 0
    while (i := flat.find(TITLE, start)) >= 0:
        after = flat[i + len(TITLE) : i + len(TITLE) + CITATION_WINDOW]
        if "2019" in after and "IEEE" in after:
            return True
        start = i + 1
    return False


def paragraphs(text: str) -> list[str]:
    """Blocks of ``text`` between blank lines, without headings (a heading alone is not prose)."""
    blocks = [b for b in re.split(r"\n[ \t]*\n", text) if b.strip()]
    return ["\n".join(line for line in b.split("\n") if not line.lstrip().startswith("#")) for b in blocks]


def mentions(text: str) -> bool:
    return MENTION.search(normalise(text)) is not None


@pytest.mark.parametrize("path", markdown_files(), ids=page_id)
def test_a_page_that_mentions_the_paper_cites_it_in_full_first(path: Path) -> None:
    blocks = paragraphs(path.read_text(encoding="utf-8"))
    first_mention = next((i for i, b in enumerate(blocks) if mentions(b)), None)
    if first_mention is None:
        return
    first_citation = next((i for i, b in enumerate(blocks) if cites(b)), None)
    assert first_citation is not None, (
        f"{page_id(path)} mentions the paper but never cites it in full: "
        f'"{TITLE}" (2019, IEEE); first mention: {blocks[first_mention][:200]!r}'
    )
    assert first_citation <= first_mention, (
        f"{page_id(path)} mentions the paper before citing it: {blocks[first_mention][:200]!r} "
        f"comes before the citation {blocks[first_citation][:200]!r}"
    )


@pytest.mark.parametrize("module", CITING_MODULES)
def test_the_modules_that_introduce_the_paper_cite_it_in_full(module: str) -> None:
    docstring = ast.get_docstring(ast.parse((ROOT / module).read_text(encoding="utf-8"))) or ""
    assert cites(docstring), f'the docstring of {module} must cite "{TITLE}" (2019, IEEE)'


def test_the_citation_check_refuses_a_page_without_year_or_publisher() -> None:
    # What the page test relies on, on texts made up for it.
    assert cites(f'see *"{TITLE}"* (2019,\nIEEE; the paper)')
    assert not cites(f'see "{TITLE}" (the paper)')
    assert not cites(f'see "{TITLE}" (the paper, 2019)')
    assert not cites('see "Dimension Reduced Instantaneous Inverse Kinematics" (2019, IEEE)')
    assert not cites(f'"{TITLE}" (the paper). ' + "x" * 40 + " 2019 IEEE")
    assert mentions("the paper's Fig. 5") and mentions("Paper eq. 11") and not mentions("the `paper` robot")


@dataclass(frozen=True)
class CodeBlock:
    path: Path
    line: int  # 1-based line of the opening fence
    language: str
    code: str

    @property
    def id(self) -> str:
        return f"{page_id(self.path)}:{self.line}"


def code_blocks(path: Path) -> list[CodeBlock]:
    """Every fenced code block of a Markdown file, dedented to its fence."""
    lines = path.read_text(encoding="utf-8").split("\n")
    blocks = []
    i = 0
    while i < len(lines):
        m = FENCE.match(lines[i])
        if m is None:
            i += 1
            continue
        fence, indent = m["fence"], m["indent"]
        end = i + 1
        while end < len(lines) and not re.fullmatch(rf"[ \t]*{re.escape(fence[0])}{{{len(fence)},}}[ \t]*", lines[end]):
            end += 1
        assert end < len(lines), f"{page_id(path)}:{i + 1}: code block never closed"
        body = [line[len(indent) :] if line.startswith(indent) else line.lstrip() for line in lines[i + 1 : end]]
        language = m["info"].split()[0].lower() if m["info"].split() else ""
        blocks.append(CodeBlock(path, i + 1, language, "\n".join(body) + "\n"))
        i = end + 1
    return blocks


def python_blocks() -> list[CodeBlock]:
    return [b for f in markdown_files() for b in code_blocks(f) if b.language in RUN_LANGUAGES]


def test_the_pages_have_python_blocks_to_run() -> None:
    ids = [b.id for b in python_blocks()]
    # The snippets the docs promise work; a page losing its block (or its fence) shows up here.
    for page in ("docs/strategies.md", "docs/figures.md", "docs/hqp.md", "docs/index.md", "README.md"):
        assert any(i.startswith(page + ":") for i in ids), f"no python block in {page}"


@pytest.mark.parametrize("block", python_blocks(), ids=lambda b: b.id)
def test_a_python_block_runs(block: CodeBlock, tmp_path: Path) -> None:
    assert not re.search(r"^\s*(from|import)\s+tests\b", block.code, re.MULTILINE), (
        f"{block.id} imports the test helpers; a documented snippet must use the public API only"
    )
    (tmp_path / "examples").symlink_to(ROOT / "examples", target_is_directory=True)
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(ROOT), env.get("PYTHONPATH", "")) if p)
    done = subprocess.run(
        [sys.executable, "-c", block.code],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert done.returncode == 0, f"{block.id} failed:\n{block.code}\n--- stderr ---\n{done.stderr[-4000:]}"
