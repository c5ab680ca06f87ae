"""Packaging: version, metadata, entry points, ``python -m granflow``."""

from __future__ import annotations

import importlib.metadata as metadata
import os
import re
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

import granflow

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def pyproject():
    with open(ROOT / "pyproject.toml", "rb") as fh:
        return tomllib.load(fh)


def _env():
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    return env


def _run(*argv, **kw):
    return subprocess.run(list(argv), capture_output=True, text=True, env=_env(),
                          stdin=subprocess.DEVNULL, timeout=120, cwd=ROOT, **kw)


def test_the_version_has_one_source(pyproject):
    """pyproject.toml states no version of its own: setuptools reads granflow.__version__."""
    assert "version" not in pyproject["project"]
    assert "version" in pyproject["project"]["dynamic"]
    assert pyproject["tool"]["setuptools"]["dynamic"]["version"] == {"attr": "granflow.__version__"}
    assert re.fullmatch(r"\d+\.\d+\.\d+([.-]?\w+)?", granflow.__version__)


def test_the_version_setuptools_reads_is_granflows(pyproject):
    from setuptools.config.expand import read_attr
    assert read_attr("granflow.__version__", root_dir=ROOT) == granflow.__version__


def test_the_changelog_has_a_section_for_this_version():
    text = (ROOT / "CHANGELOG.md").read_text(encoding="utf-8")
    versions = re.findall(r"^## \[(\d+\.\d+\.\d+[^\]]*)\]", text, flags=re.M)
    assert versions and versions[0] == granflow.__version__, versions


def test_installed_metadata_matches_when_installed(pyproject):
    try:
        dist = metadata.distribution("granflow")
    except metadata.PackageNotFoundError:
        pytest.skip("granflow is not installed (running from the source tree)")
    assert dist.version == granflow.__version__
    scripts = {ep.name: ep.value for ep in dist.entry_points if ep.group == "console_scripts"}
    assert scripts.get("granflow") == "granflow.cli:main"


def test_pyproject_declares_what_the_issue_asks(pyproject):
    project = pyproject["project"]
    assert project["requires-python"] == ">=3.11"
    names = {re.split(r"[<>=!~\[ ;]", d, maxsplit=1)[0].lower() for d in project["dependencies"]}
    assert {"fipy", "numpy", "scipy", "matplotlib"} <= names
    # nothing pinned tightly: no == and no upper bounds
    extras = project["optional-dependencies"]
    for dep in project["dependencies"] + extras["test"] + extras["docs"]:
        assert "==" not in dep and "<" not in dep, dep
    test_names = {re.split(r"[<>=!~\[ ;]", d, maxsplit=1)[0].lower()
                  for d in project["optional-dependencies"]["test"]}
    assert {"pytest", "hypothesis"} <= test_names
    assert project["scripts"]["granflow"] == "granflow.cli:main"


def test_python_m_granflow_help():
    res = _run(sys.executable, "-m", "granflow", "--help")
    assert res.returncode == 0, res.stderr
    assert "solve" in res.stdout and res.stdout.startswith("usage: granflow")
    res = _run(sys.executable, "-m", "granflow", "solve", "--help")
    assert res.returncode == 0, res.stderr
    for flag in ("--h", "--V", "--g", "--e", "--eps", "--nu-c", "--nu-E", "--psi", "--B",
                 "--method", "--json", "--profile", "--correlation-length", "--interface-L",
                 "--bed-flux"):
        assert re.search(rf"(?<![\w-]){re.escape(flag)}\b", res.stdout), flag


def test_python_m_granflow_version():
    res = _run(sys.executable, "-m", "granflow", "--version")
    assert res.returncode == 0
    assert res.stdout.strip() == f"granflow {granflow.__version__}"


def test_console_script_when_installed():
    script = shutil.which("granflow", path=os.path.dirname(sys.executable))
    if script is None:
        pytest.skip("no granflow console script beside this interpreter")
    res = _run(script, "--help")
    assert res.returncode == 0, res.stderr
    assert "solve" in res.stdout
    res = _run(script, "--version")
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == f"granflow {granflow.__version__}"


def test_every_subpackage_has_an_init():
    """setuptools' package discovery skips folders without __init__.py: their modules
    would be missing from an installed (non-editable) granflow."""
    missing = [str(d.relative_to(ROOT)) for d in (ROOT / "granflow").rglob("*")
               if d.is_dir() and d.name != "__pycache__" and any(d.glob("*.py"))
               and not (d / "__init__.py").exists()]
    assert missing == [], f"folders without __init__.py: {missing}"


def _quick_start_commands():
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    section = text.split("## Quick start", 1)[1].split("\n## ", 1)[0]
    blocks = re.findall(r"```(?:bash|sh|shell)?\n(.*?)```", section, flags=re.S)
    return [line.strip() for b in blocks for line in b.strip().splitlines() if line.strip()]


def test_readme_quick_start_is_two_commands_and_ci_runs_the_second():
    commands = _quick_start_commands()
    assert len(commands) == 2, commands
    install_run, install_test = commands
    assert install_run.startswith("python -m pip install . ") and "examples/run_annular.py" in install_run
    assert (ROOT / "examples" / "run_annular.py").exists()
    assert "'.[test]'" in install_test and "pytest" in install_test
    ci_lines = {line.strip().removesuffix(" </dev/null")
                for line in (ROOT / ".ci" / "run").read_text().splitlines()
                if not line.lstrip().startswith("#")}
    for part in install_test.split("&&"):
        assert part.strip() in ci_lines, f".ci/run does not run {part.strip()!r}"
