"""Argument handling shared by the granflow commands.

Every command builds its scene with :func:`add_scene_arguments` and
:func:`scene_from_args`, so the flags, their defaults (the paper's) and their
error messages are the same everywhere. Errors that the command line detects
itself raise :class:`UsageError`; :func:`granflow.cli.main` turns it, like any
``ValueError`` from the library, into one line on stderr and exit code 2.
"""

from __future__ import annotations

import argparse
import inspect
import json
import math
import os
import re
import sys
from collections.abc import Iterable
from typing import Any

from ..physics.coefficients import EPS_RULES
from ..physics.material import EPS_RULE_NAMES, G0_NAMES, MATERIAL_RANGES, MU_RANGE, ModelOptions
from ..physics.radial import G0_MODELS
from ..scenes import SCENES, Scene
from ..solvers.result import _num

__all__ = [
    "EXIT_OK", "EXIT_NOT_CONVERGED", "EXIT_USAGE", "EXIT_INTERNAL", "EXIT_WRITE",
    "ArgumentParser", "UsageError", "number", "positive_int",
    "add_scene_arguments", "scene_from_args", "add_output_arguments", "check_output_path",
    "one_line", "jsonable", "scalar_items", "print_json",
    "SCENES", "WALL_SCENES", "GEOMETRY_FLAGS", "MATERIAL_FLAGS", "OPTION_FLAGS",
]

#: The solver converged (or the command did what was asked).
EXIT_OK = 0
#: The solver did not converge; the output says why.
EXIT_NOT_CONVERGED = 1
#: Bad input: a parameter out of range, an unknown option, a method not available.
EXIT_USAGE = 2
#: An unexpected error inside granflow (a bug: please report it).
EXIT_INTERNAL = 3
#: An output file could not be written (a full disk, a file-size limit, a read-only
#: directory): one line says what, and that what was written before is intact.
EXIT_WRITE = 4

def _in(name: str) -> str:
    """'in (low, high)' for a material parameter, from the material's table of ranges."""
    return f"in {MATERIAL_RANGES[name]}"


#: Material flags: (flag, attribute of Material, help).
MATERIAL_FLAGS = (
    ("--e", "e", f"coefficient of normal restitution, {_in('e')}"),
    ("--eps", "eps", f"effective coefficient of restitution (friction included), {_in('eps')}"),
    ("--nu-c", "nu_c", f"critical volume fraction, {_in('nu_c')}"),
    ("--nu-E", "nu_E", "volume fraction at the fast-flow/bed interface, "
                       f"in ({MATERIAL_RANGES['nu_E'].low:g}, nu_c)"),
    ("--psi", "psi", "bumpiness of the walls in radians, in (0, pi/2]; accepts e.g. pi/6"),
    ("--B", "B", "Richman's constant of Eq. (11); default pi/(12 sqrt 2), printed 12 pi/sqrt 2"),
)

#: Model-option flags: (flag, field of ModelOptions).
OPTION_FLAGS = (
    ("--correlation-length", "correlation_length",
     "Eq. (7) as printed, or with the floor L >= 1"),
    ("--interface-L", "interface_L",
     "L in the bed flux (13)/(25): Eq. (7) with the fast-flow shear rate, or L of Eq. (16)"),
    ("--bed-flux", "bed_flux",
     "flux into the bed: (13)/(25) as printed, or continuous with the conductivity (5) at nu_E"),
    ("--shear-rate", "shear_rate",
     "annular: the shear rate u' as printed, or u' + u/r with the cylindrical divergence"),
    ("--pressure", "pressure",
     "annular: uniform as printed, or the centrifugal dp/dy = -nu u^2/r from p(0) = 1"),
    ("--bed-energy", "bed_energy",
     "the bed of (15)-(17) and (13)/(25), or the kinetic bed with (5) and (6), L of (16)"),
    ("--correlation-prefactor", "correlation_prefactor",
     "prefactor of Eq. (7): [4J/(15(1-eps^2))]^1/2 as printed, or with 2J"),
    ("--frame", "frame",
     "time-dependent frame of the physical-time runs and the stability verdicts (never a "
     "steady state): nu slaved to (p, T) without normal velocity, or mass-conserving with the "
     "normal velocity, its advection and the compression work, the fixed wall following the "
     "mass"),
    ("--bed-response", "bed_response",
     "the bed conductivity of (13)/(25) in time: re-evaluated from the interface state at every "
     "instant, or held at its value in the state being perturbed (no effect on the kinetic bed, "
     "whose conductivity is local)"),
)


#: What argparse takes for a negative number (a value) rather than a flag.
_NEGATIVE_VALUE = re.compile(
    r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$|^-(inf|infinity|nan)$|^-[0-9.]*\*?\s*pi(/[0-9.]+)?$",
    re.IGNORECASE)


class UsageError(ValueError):
    """Bad input detected by the command line itself (exit code 2)."""


class ArgumentParser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line on stderr (exit code 2).

    Option abbreviations are off: ``--h`` is the gap, never a prefix of
    ``--help``.
    """

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("allow_abbrev", False)
        super().__init__(*args, **kwargs)
        # values such as -inf, -nan, -1e5 or -pi/6 are values, not flags
        self._negative_number_matcher = _NEGATIVE_VALUE

    def error(self, message: str):
        self.exit(EXIT_USAGE, f"{self.prog}: error: {one_line(message)} "
                              f"(see '{self.prog} --help')\n")

    def parse_args(self, args=None, namespace=None):
        """As argparse, but unknown arguments are reported by the subcommand that got them."""
        parsed, extra = self.parse_known_args(args, namespace)
        if extra:
            command = getattr(parsed, "command", None)
            prog = f"{self.prog} {command}" if command else self.prog
            self.exit(EXIT_USAGE, f"{prog}: error: unrecognized arguments: {' '.join(extra)} "
                                  f"(see '{prog} --help')\n")
        return parsed


def one_line(text: Any) -> str:
    """``str(text)`` with its line breaks and runs of blanks folded into single spaces."""
    return " ".join(str(text).split())


_PI_FORM = re.compile(r"^\s*([0-9]*\.?[0-9]*(?:[eE][-+]?[0-9]+)?)\s*\*?\s*pi"
                      r"\s*(?:/\s*([0-9]*\.?[0-9]+))?\s*$")


def number(text: str) -> float:
    """Parse a float, also in the forms ``pi``, ``pi/6``, ``2pi/3``, ``0.5*pi``.

    Range checks are left to the library, so that the message is the
    library's, naming the parameter, its value and the allowed range.
    """
    try:
        return float(text)
    except ValueError:
        pass
    m = _PI_FORM.match(text)
    if m:
        factor = float(m.group(1)) if m.group(1) not in ("", ".") else 1.0
        divisor = float(m.group(2)) if m.group(2) else 1.0
        if divisor != 0:
            return factor * math.pi / divisor
    raise argparse.ArgumentTypeError(f"not a number: {text!r}")


def positive_int(text: str) -> int:
    """Parse an integer >= 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {value}")
    return value


#: The scenes driven by a moving wall (the paper's): the commands that vary V take these.
WALL_SCENES = tuple(name for name, cls in SCENES.items() if "V" in inspect.signature(cls).parameters)

#: Geometry flags: (flag, constructor argument). A flag is allowed for the scenes whose
#: constructor takes its argument.
GEOMETRY_FLAGS = (("--h", "h"), ("--V", "V"), ("--g", "g"), ("--theta", "theta"), ("--H", "H"))


def add_scene_arguments(parser: argparse.ArgumentParser, *, with_V: bool = True,
                        scenes: tuple[str, ...] | None = None) -> None:
    """Add the scene positional and the geometry, material and model-option flags.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The subcommand's parser.
    with_V : bool
        Add ``--V`` (a command that sweeps V may add its own range flags instead).
    scenes : tuple of str, optional
        The scenes the command takes (default: every scene of :data:`SCENES`;
        :data:`WALL_SCENES` for a command that varies the wall velocity).

    Every flag defaults to None, meaning "the paper's value for this scene";
    :func:`scene_from_args` fills them in.
    """
    scenes = tuple(SCENES) if scenes is None else tuple(scenes)
    parser.add_argument("scene", choices=scenes,
                        help="; ".join(f"{name}: {SCENES[name].summary}" for name in scenes))
    geo = parser.add_argument_group("geometry and driving (default: the paper's values)")
    geo.add_argument("--h", type=number, metavar="H",
                     help=f"gap in grain diameters ({scene_defaults('h')})")
    if with_V:
        geo.add_argument("--V", type=number, metavar="V",
                         help="velocity of the moving wall in units of (P/rho_p)^1/2 "
                              f"({scene_defaults('V')})")
    geo.add_argument("--g", type=number, metavar="G",
                     help=f"gravity in units of P/(rho_p d) ({scene_defaults('g')}; the other "
                          "scenes have no gravity)")
    if "inclined" in scenes:
        geo.add_argument("--theta", type=number, metavar="DEG",
                         help="inclined: angle of the plane in degrees, in (0, 90) "
                              f"({scene_defaults('theta')}; steady flow needs the window of the "
                              "material, which the output names)")
        geo.add_argument("--H", type=number, metavar="H",
                         help="inclined: depth of the layer in grain diameters, in [1, 1e4] "
                              f"({scene_defaults('H')}; units d, (g d)^1/2, rho_p g d)")
    mat = parser.add_argument_group(
        "material (default: the paper's set of the scene, planar sec. 2.3, annular sec. 3.3; "
        "inclined: the planar set)")
    for flag, dest, text in MATERIAL_FLAGS:
        mat.add_argument(flag, dest=dest, type=number, metavar=dest.upper(), help=text)
    mat.add_argument("--g0", dest="g0", choices=G0_NAMES, default=None,
                     help="radial distribution function at contact (default paper): "
                          + "; ".join(f"{n}: {G0_MODELS[n].formula.removeprefix('g0 = ')}"
                                      for n in G0_NAMES))
    mat.add_argument("--mu", dest="mu", type=number, metavar="MU",
                     help=f"friction coefficient of the grains, in {MU_RANGE}: eps follows from e "
                          "and mu by --eps-rule instead of --eps")
    mat.add_argument("--eps-rule", dest="eps_rule", choices=EPS_RULE_NAMES, default=None,
                     help="how eps is set: given (--eps, default) or from --e and --mu, "
                          + "; ".join(f"{n}: {f}" for n, (f, _) in EPS_RULES.items())
                          + " (default with --mu: chialvo-sundaresan)")
    opt = parser.add_argument_group("model options (default: the printed equations)")
    for flag, dest, text in OPTION_FLAGS:
        allowed = ModelOptions._ALLOWED[dest]
        opt.add_argument(flag, dest=dest, choices=allowed, default=None,
                         help=f"{text} (default {allowed[0]})")


def scene_defaults(name: str) -> str:
    """The default of a constructor argument in every scene that takes it, e.g. 'planar 70, annular 50'."""
    out = []
    for kind, cls in SCENES.items():
        param = inspect.signature(cls).parameters.get(name)
        if param is not None and param.default is not inspect.Parameter.empty:
            out.append(f"{kind} {param.default:g}")
    return ", ".join(out)


def scene_from_args(args: argparse.Namespace, **overrides) -> Scene:
    """The scene described by the parsed flags, with the paper's defaults elsewhere.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed by a parser prepared with :func:`add_scene_arguments`.
    **overrides
        Constructor arguments that take precedence (e.g. ``V=`` in a sweep).

    Raises
    ------
    UsageError
        ``--g`` given for the annular scene.
    ValueError
        From the library, for a parameter out of range (it names the parameter).
    """
    cls = SCENES[args.scene]
    if not cls.has_gravity and getattr(args, "g", None) is not None:
        raise UsageError(f"--g = {args.g:g} is not allowed for the {args.scene} scene, "
                         "which has no gravity" + (" (gravity is its unit)" if "theta" in
                                                   inspect.signature(cls).parameters else "")
                         + ": remove --g")
    takes = inspect.signature(cls).parameters
    for flag, name in GEOMETRY_FLAGS:
        value = getattr(args, name, None)
        if value is not None and name not in takes:
            allowed = " ".join(f for f, n in GEOMETRY_FLAGS if n in takes)
            raise UsageError(f"{flag} = {value:g} is not allowed for the {args.scene} scene: its "
                             f"geometry flags are {allowed}")
    defaults = cls()  # the paper's scene; its material is the paper's set
    material_changes = {dest: getattr(args, dest) for _, dest, _ in MATERIAL_FLAGS
                        if getattr(args, dest, None) is not None}
    material_changes.update(_closure_changes(args))
    material = defaults.material
    if material_changes:
        label = ", ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}"
                          for k, v in material_changes.items())
        material = material.replace(name=f"{material.name} with {label}", **material_changes)
    option_changes = {dest: getattr(args, dest) for _, dest, _ in OPTION_FLAGS
                      if getattr(args, dest, None) is not None}
    kwargs: dict[str, Any] = dict(material=material, options=ModelOptions(**option_changes))
    for _, name in GEOMETRY_FLAGS:
        value = getattr(args, name, None)
        if value is not None:
            kwargs[name] = value
    kwargs.update(overrides)
    return cls(**kwargs)


def _closure_changes(args: argparse.Namespace) -> dict:
    """The material's g0, mu and eps_rule from ``--g0``, ``--mu`` and ``--eps-rule``."""
    changes: dict[str, Any] = {}
    g0, mu, rule = (getattr(args, k, None) for k in ("g0", "mu", "eps_rule"))
    if g0 is not None:
        changes["g0"] = g0
    if mu is None and rule not in (None, "given"):
        raise UsageError(f"--eps-rule {rule} needs --mu (the friction coefficient)")
    if mu is not None:
        if getattr(args, "eps", None) is not None:
            raise UsageError("--eps and --mu are exclusive: --mu sets eps from e by --eps-rule; "
                             "give one of them")
        if rule == "given":
            raise UsageError("--mu needs a rule for eps: --eps-rule "
                             + " or ".join(EPS_RULES) + " (the default with --mu)")
        changes.update(mu=mu, eps_rule=rule or next(iter(EPS_RULES)))
    return changes


def add_output_arguments(parser: argparse.ArgumentParser) -> None:
    """``--json`` and ``--verbose``, shared by every command."""
    out = parser.add_argument_group("output")
    out.add_argument("--json", action="store_true",
                     help="print exactly one JSON object on stdout instead of a table")
    out.add_argument("-v", "--verbose", action="count", default=0,
                     help="log progress on stderr (-vv for debug messages)")


def check_output_path(flag: str, path: str | None) -> None:
    """Raise UsageError when ``path`` cannot be written (checked before any solve).

    The file is opened for appending, which is what tells (permissions,
    read-only or virtual file systems, an empty name); a file that did not
    exist before is removed again.
    """
    if path is None:
        return
    if os.path.isdir(path):
        raise UsageError(f"{flag} = {path!r} is a directory: give a file name")
    parent = os.path.dirname(os.path.abspath(path)) if path else ""
    if path and not os.path.isdir(parent):
        raise UsageError(f"{flag} = {path!r}: the directory {parent!r} does not exist")
    existed = os.path.exists(path)
    try:
        with open(path, "a"):
            pass
    except OSError as exc:
        reason = exc.strerror or type(exc).__name__
        raise UsageError(f"{flag} = {path!r} cannot be written: {reason}") from None
    if not existed:
        try:
            os.remove(path)
        except OSError:
            pass


def jsonable(value: Any) -> Any:
    """Plain JSON values: NumPy scalars to Python, non-finite floats to None.

    Dicts, lists and tuples are converted recursively; anything that is not a
    JSON scalar (an array, an object) becomes None, so pass scalars.
    """
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, (bool, str)) or value is None:
        return value
    if hasattr(value, "item") and getattr(value, "ndim", 0) == 0:
        value = value.item()
    if isinstance(value, bool):
        return value
    if isinstance(value, int):
        return value
    if isinstance(value, float):
        return _num(value)
    return None


def scalar_items(mapping: dict, skip: Iterable[str] = ()) -> dict:
    """The entries of ``mapping`` that are JSON scalars (numbers, strings, booleans)."""
    out = {}
    for k, v in mapping.items():
        if k in skip:
            continue
        if hasattr(v, "item") and getattr(v, "ndim", 1) == 0:
            v = v.item()
        if isinstance(v, (bool, int, float, str)):
            out[str(k)] = jsonable(v)
    return out


def print_json(obj: dict, stream=None) -> None:
    """Print one JSON object (strict JSON: no NaN) on one line."""
    stream = sys.stdout if stream is None else stream
    stream.write(json.dumps(jsonable(obj), allow_nan=False) + "\n")
    stream.flush()
