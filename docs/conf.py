"""Sphinx configuration of granflow's documentation.

Build the site (the gallery runs the quick examples, a few minutes)::

    python -m pip install '.[docs]'
    python -m sphinx -W -b html docs docs/_build/html

Without running the examples (what CI does)::

    python -m sphinx -W -b html -D plot_gallery=0 docs docs/_build/html
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent
ROOT = DOCS.parent
sys.path.insert(0, str(DOCS / "_ext"))
sys.path.insert(0, str(ROOT))

import granflow  # noqa: E402

project = "granflow"
author = "the granflow authors"
copyright = "the granflow authors"
release = version = granflow.__version__

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "numpydoc",
    "myst_parser",
    "sphinx_gallery.gen_gallery",
    "granflow_api",
    "granflow_pages",
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build", "**.ipynb_checkpoints", "auto_examples/*.ipynb",
                    "auto_examples/*.py", "auto_examples/*.zip", "auto_examples/*.json"]

# --- MyST: the Markdown pages -------------------------------------------------------------
myst_enable_extensions = ["colon_fence", "deflist", "dollarmath"]
myst_heading_anchors = 3

# --- autodoc, autosummary and numpydoc ----------------------------------------------------
autodoc_default_options = {"member-order": "bysource"}
autodoc_typehints = "signature"
# Annotations in full (``typing.Any``, not ``~typing.Any``): Sphinx cannot parse the short
# form inside a subscript (``dict[str, ~typing.Any]``) and would report a broken reference.
autodoc_typehints_format = "fully-qualified"
# granflow's docstrings never start with a signature line; a first line such as
# ``error(message: string)`` comes from an inherited standard-library docstring.
autodoc_docstring_signature = False
autodoc_preserve_defaults = True
autosummary_generate = False          # the pages come from granflow_api, not from stubs
add_module_names = False
# numpydoc's own member tables would need a stub page per method: autodoc's :members: lists
# them instead.
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False

# --- cross-references ---------------------------------------------------------------------
# A reference that resolves to nothing is an error under -W.
nitpicky = True
# The site is built without network access, so there is no intersphinx inventory of
# Python, NumPy, SciPy or FiPy to resolve their names against: names of those packages
# (mostly type annotations in signatures) are not linked. Names of granflow are always
# checked.
nitpick_ignore_regex = [
    (r"py:.*", r"(numpy|np|scipy|fipy|matplotlib|dask|distributed|threadpoolctl|pandas)(\..*)?"),
    (r"py:.*", r"(concurrent|collections|typing|pathlib|argparse|dataclasses|os|io|json|enum"
               r"|functools|abc|types|logging|subprocess|csv)(\..*)?"),
    (r"py:.*", r"(float|int|str|bool|bytes|dict|list|tuple|set|frozenset|object|type|None"
               r"|complex|callable|Callable|Iterable|Iterator|Sequence|Mapping|Any|Path"
               r"|NDArray|ArrayLike|TextIO|Executor|Future|Namespace|ArgumentParser|Self"
               r"|Exception|ValueError|TypeError|RuntimeError|KeyboardInterrupt|NamedTuple"
               r"|optional|array|array_like|ndarray|sparse matrix|file|path-like)"),
]

# --- sphinx-gallery: examples/ ------------------------------------------------------------
# Examples that take minutes are never run by the build: their page shows the figure
# their last full run stored (see granflow_pages.STORED_FIGURES).
LONG_EXAMPLES = ["stability_decreasing_branch.py"]
os.environ.setdefault("GRANFLOW_OUTPUT", str(DOCS / "_build" / "example_output"))
os.environ.setdefault("MPLBACKEND", "Agg")
sphinx_gallery_conf = {
    "examples_dirs": str(ROOT / "examples"),
    "gallery_dirs": "auto_examples",
    # run every example except the long ones
    "filename_pattern": r"^((?!" + "|".join(n.replace(".", r"\.") for n in LONG_EXAMPLES) + r").)*$",
    "ignore_pattern": r"(__init__|conftest)\.py",
    "within_subsection_order": "FileNameSortKey",
    "download_all_examples": False,
    "remove_config_comments": True,
    "show_memory": False,
    "min_reported_time": 1,
    "reset_modules": ("matplotlib", "granflow_pages.example_file"),
    "reset_modules_order": "both",
    "abort_on_example_error": True,
}

# --- HTML ---------------------------------------------------------------------------------
html_theme = "pydata_sphinx_theme"
html_title = f"granflow {release}"
html_theme_options = {
    "navigation_with_keys": False,
    "show_toc_level": 2,
    "navbar_align": "left",
}
html_static_path: list[str] = []
html_last_updated_fmt = None
