"""The documentation's sources: the README's links and commands, the pages they moved to.

The site itself is built by CI (``.ci/run``: ``python -m sphinx -W`` without running the
examples), which checks every docstring and cross-reference; these tests check, without
Sphinx, what the pages must say and what the build relies on.
"""

from __future__ import annotations

import ast
import dataclasses
import re
import subprocess
import sys
from pathlib import Path

import pytest

import granflow

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
README = (ROOT / "README.md").read_text(encoding="utf-8")
BUILD = "python -m sphinx -W -b html docs docs/_build/html"


def _pages() -> dict[str, str]:
    return {str(p.relative_to(DOCS)): p.read_text(encoding="utf-8") for p in DOCS.rglob("*.md")
            if "_build" not in p.parts and "auto_examples" not in p.parts}


def _code_lines(text: str) -> list[str]:
    """The lines of the shell code blocks (```bash, ```sh or a bare ```) of a Markdown text."""
    out, language = [], None
    for line in text.splitlines():
        if line.startswith("```"):
            language = line[3:].strip() if language is None else None
        elif language in ("", "bash", "sh", "shell") and line.strip():
            out.append(line.strip())
    return out


def test_readme_links_point_at_files_of_the_repository():
    links = re.findall(r"\]\(([^)]+)\)", README)
    local = [link for link in links if "://" not in link]
    assert len(local) >= 10, local
    for link in local:
        assert (ROOT / link.split("#")[0]).exists(), link


def test_readme_names_the_docs_extra_and_the_build_command():
    lines = _code_lines(README)
    assert "python -m pip install '.[docs]'" in lines
    assert BUILD in lines


def test_getting_started_has_the_readme_quick_start_verbatim():
    section = README.split("## Quick start", 1)[1].split("\n## ", 1)[0]
    quick = _code_lines(section)
    assert len(quick) == 2
    page = _code_lines((DOCS / "getting-started.md").read_text(encoding="utf-8"))
    for command in quick + ["python -m pip install '.[docs]'", BUILD]:
        assert command in page, command


def test_ci_builds_the_docs_with_warnings_as_errors_without_running_the_examples():
    ci = [line.strip() for line in (ROOT / ".ci" / "run").read_text().splitlines()
          if not line.lstrip().startswith("#")]
    assert "python -m pip install '.[docs]'" in ci
    build = [line for line in ci if line.startswith("python -m sphinx")]
    assert len(build) == 1 and " -W " in build[0] and "plot_gallery=0" in build[0], build


def test_the_guide_index_lists_every_page_of_its_folder():
    index = (DOCS / "guide" / "index.md").read_text(encoding="utf-8")
    toctree = re.search(r"```\{toctree\}\n(.*?)```", index, flags=re.S).group(1)
    assert ":glob:" in toctree and re.search(r"^\*$", toctree, flags=re.M), toctree


@pytest.mark.parametrize("page", sorted(p.name for p in (DOCS / "guide").glob("*.md")))
def test_each_guide_page_has_a_title(page):
    text = (DOCS / "guide" / page).read_text(encoding="utf-8")
    first = next(line for line in text.splitlines() if line.strip() and not line.startswith("%"))
    assert first.startswith("# "), (page, first)


def test_every_model_option_and_method_is_documented():
    text = "\n".join(_pages().values())
    for field in dataclasses.fields(granflow.ModelOptions):
        assert field.name in text, f"ModelOptions.{field.name} is on no page of docs/"
    for name in granflow.METHODS:
        assert f'method="{name}"' in text, name
    for command in ("solve", "branch", "stability"):
        assert f"granflow {command}" in (DOCS / "guide" / "command-line.md").read_text(), command


def test_the_validation_page_includes_the_generated_report():
    page = (DOCS / "validation.md").read_text(encoding="utf-8")
    assert "```{include} ../validation/report.md" in page


def _gallery_settings():
    code = ("import runpy, json; c = runpy.run_path('docs/conf.py'); "
            "print(json.dumps([c['LONG_EXAMPLES'], c['sphinx_gallery_conf']['filename_pattern']]))")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True,
                         timeout=120, check=True).stdout
    import json
    return json.loads(out.strip().splitlines()[-1])


def test_the_gallery_runs_the_quick_examples_and_never_the_long_ones():
    long, pattern = _gallery_settings()
    assert "stability_decreasing_branch.py" in long
    for path in (ROOT / "examples").glob("*.py"):
        runs = re.search(pattern, str(path)) is not None
        assert runs == (path.name not in long), path.name


@pytest.mark.parametrize("example", sorted(p.name for p in (ROOT / "examples").glob("*.py")))
def test_each_example_docstring_starts_with_an_underlined_title(example):
    doc = ast.get_docstring(ast.parse((ROOT / "examples" / example).read_text(encoding="utf-8")))
    title, underline = doc.splitlines()[:2]
    assert underline == "=" * len(title), (example, title, underline)
