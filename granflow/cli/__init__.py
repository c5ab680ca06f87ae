"""The ``granflow`` command line (also ``python -m granflow``).

Usage::

    granflow solve planar|annular [--h H --V V --g G --e E --eps EPS --nu-c NU_C
                                   --nu-E NU_E --psi PSI --B B]
                                  [--correlation-length printed|floor]
                                  [--interface-L fast|bed] [--bed-flux paper|continuous]
                                  [--method bvp|transient] [--json] [--profile FILE.csv]
    granflow solve inclined [--theta DEG --H H] [material, --correlation-length, ...]
                            [--method bvp|transient] [--json] [--profile FILE.csv]

Exit codes (every command): 0 success, 1 a solver did not converge (the output
says why), 2 bad input (one line on stderr that names the parameter; argparse
errors too), 3 an unexpected internal error (a bug), 4 an output file could
not be written (a full disk, a file-size limit, a read-only directory: one line
on stderr says what could not be written and that what was written before is
intact), 130 interrupted.

How to add a command
--------------------
Commands live in modules of this package, listed by name in :data:`COMMANDS`.
A command module ``granflow/cli/NAME.py`` exposes two functions:

``add_parser(subparsers)``
    Registers one or more subcommands with ``subparsers.add_parser(...)``
    (``subparsers`` is the object returned by ``add_subparsers``; its parsers
    are :class:`granflow.cli.common.ArgumentParser`, whose errors are one
    line). Use :func:`granflow.cli.common.add_scene_arguments` for the scene
    positional and the ``--h --V --g``, material and model-option flags, and
    :func:`granflow.cli.common.add_output_arguments` for ``--json`` and
    ``--verbose``. Give every flag ``default=None`` when "not given" must be
    told apart from a value.

``run(args) -> int``
    Does the work and returns the exit code (use the ``EXIT_*`` constants of
    :mod:`granflow.cli.common`). A module that registers several subcommands
    (say ``branch`` and ``stability``) gets them all in one ``run`` and
    dispatches on ``args.command``, the subcommand's name. Build the scene
    with :func:`granflow.cli.common.scene_from_args`. Printing is done here
    (never in the library): with ``--json`` exactly one JSON object on
    stdout (:func:`granflow.cli.common.print_json`), otherwise a short table.
    Let a ``ValueError`` from the library propagate, or raise
    :class:`granflow.cli.common.UsageError` for a problem the command line
    finds itself: :func:`main` prints it as one line and returns 2.

Then add ``"NAME"`` to :data:`COMMANDS`; ``tests/test_cli.py`` checks that each
listed module follows this pattern.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import sys
from collections.abc import Sequence

from .. import __version__
from .common import EXIT_INTERNAL, EXIT_USAGE, EXIT_WRITE, ArgumentParser, one_line

__all__ = ["COMMANDS", "build_parser", "main"]

#: Modules of this package that register commands, in the order of ``--help``.
COMMANDS = ("solve", "branch")

PROG = "granflow"


def build_parser() -> tuple[argparse.ArgumentParser, dict]:
    """The top-level parser and a map from subcommand name to its ``run`` function."""
    parser = ArgumentParser(
        prog=PROG,
        description="granflow: dense, inhomogeneous granular shear flows with extended "
                    "kinetic theory. Run 'granflow COMMAND --help' for a command's options.")
    parser.add_argument("--version", action="version", version=f"{PROG} {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=ArgumentParser)
    sub.required = True
    runners = {}
    for name in COMMANDS:
        module = importlib.import_module(f"{__name__}.{name}")
        before = set(sub.choices)
        module.add_parser(sub)
        for command in set(sub.choices) - before:
            runners[command] = module.run
    return parser, runners


def _configure_logging(verbosity: int):
    """-v: granflow's INFO messages on stderr, -vv its DEBUG messages; other libraries' stay out.

    The handler is granflow's own (FiPy logs its configuration, conda and nix
    probes at import; those are not granflow's progress). Returns the function
    that undoes it (when :func:`main` returns, for a caller in the same process).
    """
    if verbosity <= 0:
        return lambda: None
    logger = logging.getLogger("granflow")
    level = logger.level
    logger.setLevel(logging.INFO if verbosity == 1 else logging.DEBUG)
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter("%(asctime)s %(name)s %(levelname)s: %(message)s"))
    logger.addHandler(handler)

    def undo():
        logger.removeHandler(handler)
        logger.setLevel(level)
    return undo


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line and return its exit code.

    Parameters
    ----------
    argv : sequence of str, optional
        The arguments without the program name (default ``sys.argv[1:]``).

    Returns
    -------
    int
        0 success, 1 not converged, 2 bad input, 3 internal error, 4 an output file
        could not be written, 130 interrupted.
    """
    parser, runners = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help, --version and argparse errors
        code = exc.code
        return code if isinstance(code, int) else (0 if code is None else EXIT_USAGE)
    undo_logging = _configure_logging(getattr(args, "verbose", 0))
    prog = f"{PROG} {args.command}"
    try:
        return _run(runners[args.command], args, prog)
    finally:
        undo_logging()


def _run(runner, args, prog: str) -> int:
    """One command, its errors as exit codes (module docstring)."""
    try:
        return int(runner(args))
    except ValueError as exc:  # bad input, from the library or the command line
        print(f"{prog}: error: {one_line(exc)}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return 130
    except OSError as exc:  # an output that could not be written (its message says what is intact)
        logging.getLogger(__name__).debug("write error", exc_info=True)
        text = exc.strerror or str(exc)
        if exc.filename and str(exc.filename) not in text:
            text = f"{exc.filename}: {text}"
        print(f"{prog}: error: {one_line(text)}", file=sys.stderr)
        return EXIT_WRITE
    except Exception as exc:
        logging.getLogger(__name__).debug("internal error", exc_info=True)
        print(f"{prog}: internal error ({type(exc).__name__}: {one_line(exc)}); please "
              "report it (run with -vv for the traceback)", file=sys.stderr)
        return EXIT_INTERNAL
