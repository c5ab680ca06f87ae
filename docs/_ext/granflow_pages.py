"""Pages of the site that come from files outside docs/.

The examples that take minutes (``conf.LONG_EXAMPLES``) are shown by the gallery without
being run; their page gets the figure that their last full run stored in the repository.
"""

from __future__ import annotations

#: Example (file name) -> (the figure its last full run stored, relative to the repository
#: root, and where that run's numbers are).
STORED_FIGURES = {
    "stability_decreasing_branch.py": (
        "validation/figures/stability_decreasing_branch.png",
        "validation/results/stability_study.json, read by the validation report"),
}


def _add_stored_figure(app, docname, source):
    if not docname.startswith("auto_examples/"):
        return
    name = docname.split("/", 1)[1] + ".py"
    if name not in STORED_FIGURES:
        return
    figure, numbers = STORED_FIGURES[name]
    text = source[0]
    block = (f"\n.. rubric:: Stored figure\n\n"
             f"This example takes minutes and is not run by the documentation build. The figure "
             f"below is the one its last full run saved (``{figure}``); the numbers of that run "
             f"are in ``{numbers}``.\n\n"
             f".. image:: ../../{figure}\n   :alt: the figure of {name}\n\n")
    marker = ".. GENERATED FROM PYTHON SOURCE LINES"
    first = text.find(marker)
    second = text.find(marker, first + 1) if first >= 0 else -1
    at = second if second >= 0 else len(text)
    source[0] = text[:at] + block + text[at:]


def example_file(gallery_conf, fname, when):
    """Give the example being run its ``__file__``, as ``python examples/NAME.py`` does.

    sphinx-gallery runs an example's code in a module namespace without ``__file__``, and the
    examples place their output beside themselves (``Path(__file__).parent / "output"``).
    The name is set in ``builtins`` for the run, where a module-level lookup finds it, and
    removed afterwards. (``sphinx_gallery_conf["reset_modules"]``, called before and after
    each example.)
    """
    import builtins
    if when == "before" and fname is not None:
        builtins.__file__ = str(fname)
    elif hasattr(builtins, "__file__"):
        del builtins.__file__


def setup(app):
    app.connect("source-read", _add_stored_figure)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
