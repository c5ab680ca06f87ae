"""The API reference, generated from the code at every build.

Every module of granflow gets a page ``api/generated/<module>.rst``: its
docstring, a table of its ``__all__`` and the full documentation of the names
it defines itself (those of its ``__all__``, or without one its classes and
functions not starting with ``_``, and the constants with a ``#:`` comment).
Each object is documented once, in the module that defines it; a package's
page lists the names it exports (``granflow.__all__`` and each subpackage's
``__all__``) with links to where they are documented, and its submodules. A
name another engineer adds to an ``__all__`` therefore gets its entry without
any edit here.

Cross-references may name an object by any path it can be imported from
(``granflow.Planar``, ``granflow.scenes.Planar``), or relative to the module
or class being documented (``:class:`Term``` inside
``granflow.solvers.transient.energy_terms``): a ``missing-reference`` handler
imports the target and points the link at the object's one documented entry.
A target that cannot be imported, or is not documented, stays unresolved, so
``nitpicky`` reports it.

At the end of reading, every name of every package's ``__all__`` is checked
to resolve to a documented object; one that does not is a warning (an error
under ``-W``).
"""

from __future__ import annotations

import ast
import importlib
import inspect
import pkgutil
import re
import types
from pathlib import Path

from sphinx.pycode import ModuleAnalyzer
from sphinx.util import logging

logger = logging.getLogger(__name__)

PACKAGE = "granflow"
OUT = Path("api") / "generated"


def _modules(package: str) -> list[str]:
    """Every module of the package, the package first, in import-path order."""
    pkg = importlib.import_module(package)
    names = [package] + [m.name for m in pkgutil.walk_packages(pkg.__path__, package + ".")]
    return sorted(names, key=lambda n: n.split("."))


def _defined_names(module: types.ModuleType) -> set[str]:
    """Names bound at the top level of the module's own source (def, class, assignment)."""
    try:
        tree = ast.parse(inspect.getsource(module))
    except (OSError, TypeError):
        return set()
    names = set()
    for node in tree.body:
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
            names.add(node.name)
        elif isinstance(node, ast.Assign):
            for t in node.targets:
                names |= {n.id for n in ast.walk(t) if isinstance(n, ast.Name)}
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            names.add(node.target.id)
    return names


def _own_members(modname: str, module: types.ModuleType) -> list[str]:
    """Names to document on the module's page: its own definitions that are public."""
    defined = _defined_names(module)
    if hasattr(module, "__all__"):
        public = list(module.__all__)
    else:   # a module without __all__: its classes and functions without a leading underscore
        public = sorted(n for n in defined if not n.startswith("_")
                        and (inspect.isclass(getattr(module, n, None))
                             or inspect.isfunction(getattr(module, n, None))))
    try:
        commented = [name for (cls, name) in ModuleAnalyzer.for_module(modname).find_attr_docs()
                     if cls == ""]
    except Exception:  # no source to analyse
        commented = []
    members = [n for n in public if n in defined]
    members += [n for n in commented if n in defined and n not in members and not n.startswith("_")]
    return members


def _directive(module: types.ModuleType, modname: str, name: str) -> list[str]:
    obj = getattr(module, name)
    full = f"{modname}.{name}"
    if inspect.isclass(obj):
        if issubclass(obj, BaseException):
            return [f".. autoexception:: {full}", "   :members:", ""]
        return [f".. autoclass:: {full}", "   :members:", ""]
    if inspect.isfunction(obj) or inspect.isbuiltin(obj):
        return [f".. autofunction:: {full}", ""]
    if callable(obj) and not isinstance(obj, type):
        return [f".. autofunction:: {full}", ""]
    return [f".. autodata:: {full}", "   :no-value:" if _long_value(obj) else "", ""]


def _long_value(obj) -> bool:
    return len(repr(obj)) > 120


def _heading(text: str, char: str = "=") -> list[str]:
    return [text, char * len(text), ""]


def _children(modname: str, all_modules: list[str]) -> list[str]:
    depth = modname.count(".") + 1
    return [m for m in all_modules if m.startswith(modname + ".") and m.count(".") == depth]


#: (id of a documented object, its name) -> the path under which it is documented: data
#: (a Material, a dict, a float) carry no name of their own, so an alias path such as
#: ``granflow.PLANAR_PAPER`` is resolved through this table.
REGISTRY: dict[tuple[int, str], str] = {}


def write_pages(srcdir: Path) -> dict[str, str]:
    """Write one page per module; return the documented paths (and fill :data:`REGISTRY`)."""
    out = srcdir / OUT
    out.mkdir(parents=True, exist_ok=True)
    modules = _modules(PACKAGE)
    loaded = {name: importlib.import_module(name) for name in modules}
    own = {name: _own_members(name, mod) for name, mod in loaded.items()}
    documented: dict[str, str] = {}
    for modname, names in own.items():       # first every object's one home ...
        documented[modname] = modname
        for name in names:
            documented[f"{modname}.{name}"] = f"{modname}.{name}"
            REGISTRY[(id(getattr(loaded[modname], name)), name)] = f"{modname}.{name}"
    for modname, module in loaded.items():   # ... then the pages, which link to the homes
        text = _page(modname, module, own[modname], _children(modname, modules))
        page = out / f"{modname}.rst"
        if not page.exists() or page.read_text(encoding="utf-8") != text:
            page.write_text(text, encoding="utf-8")
    for page in out.glob("*.rst"):           # pages of modules that no longer exist
        if page.stem not in loaded:
            page.unlink()
    return documented


def _page(modname: str, module: types.ModuleType, own: list[str], kids: list[str]) -> str:
    is_package = hasattr(module, "__path__")
    lines = [".. This page is generated by docs/_ext/granflow_api.py at every build.", ""]
    lines += _heading(f"``{modname}``")
    lines += [f".. automodule:: {modname}", "   :no-members:", ""]
    exported = list(getattr(module, "__all__", []))
    if exported:
        lines += [".. rubric:: " + ("Names it exports" if is_package else "Public names"), "",
                  ".. autosummary::", ""]
        for name in exported:
            # a name defined here by its name; one imported by the path of its home, where
            # its docstring (or the #: comment of a constant) is
            home = None if name in own else _home(f"{modname}.{name}", getattr(module, name))
            if home and home != f"{modname}.{name}":
                # autosummary wants names below the current module written relative to it
                lines.append(f"   ~{home.removeprefix(modname + '.')}")
            else:
                lines.append(f"   {name}")
        lines += [""]
    if kids:
        lines += [".. rubric:: Subpackages and modules", "", ".. autosummary::", ""]
        lines += [f"   {kid.rpartition('.')[2]}" for kid in kids]
        lines += ["", ".. toctree::", "   :hidden:", ""]
        lines += [f"   {kid}" for kid in kids]
        lines += [""]
    if own:
        lines += [".. rubric:: Defined in this module", "", f".. currentmodule:: {modname}", ""]
        for name in own:
            lines += _directive(module, modname, name)
    return "\n".join(lines) + "\n"


# --- resolving references by import ------------------------------------------------------


_MISSING = object()


def _import(path: str):
    """The object at a dotted path, or :data:`_MISSING`."""
    parts = path.split(".")
    for i in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:i]))
        except ImportError:
            continue
        except Exception:
            return _MISSING
        for attr in parts[i:]:
            value = getattr(obj, attr, _MISSING)
            if value is _MISSING and inspect.isclass(obj) and _mentions(obj, attr):
                return _Attribute(obj, attr)
            if value is _MISSING:
                return _MISSING
            obj = value
        return obj
    return _MISSING


class _Attribute:
    """An instance attribute of a granflow class (set in a method, not on the class)."""

    def __init__(self, owner, name):
        self.owner, self.name = owner, name


def _mentions(cls, attr: str) -> bool:
    """Whether a granflow class sets ``self.<attr>`` in its source."""
    if not cls.__module__.startswith(PACKAGE):
        return False
    try:
        source = inspect.getsource(cls)
    except (OSError, TypeError):
        return False
    return re.search(rf"\bself\.{re.escape(attr)}\s*[:=]", source) is not None


def _home(path: str, obj) -> str | None:
    """The path under which the object is documented (or would be): its module and name."""
    if isinstance(obj, types.ModuleType):
        return obj.__name__
    if isinstance(obj, _Attribute):
        owner = _home(obj.owner.__qualname__, obj.owner)
        return f"{owner}.{obj.name}" if owner else None
    last = path.rpartition(".")[2]
    if (id(obj), last) in REGISTRY:
        return REGISTRY[(id(obj), last)]
    target = obj.fget if isinstance(obj, property) else obj
    if inspect.isclass(target) or inspect.isfunction(target) or inspect.ismethod(target):
        qual = target.__qualname__
        if "<" not in qual:
            return f"{target.__module__}.{qual}"
    # data or an attribute: the owner's home and the last name
    owner_path = path.rpartition(".")[0]
    owner = _import(owner_path) if owner_path else _MISSING
    if owner is not _MISSING and owner is not obj:
        home = _home(owner_path, owner)
        if home:
            return f"{home}.{last}"
    return None


def _candidates(target: str, modname: str | None, clsname: str | None) -> list[str]:
    """Paths the target may mean, from the most specific: in the class, the module, its parents."""
    name = target.lstrip(".")
    out = []
    if modname:
        if clsname:
            out.append(f"{modname}.{clsname}.{name}")
        parts = modname.split(".")
        for i in range(len(parts), 0, -1):
            out.append(".".join(parts[:i] + [name]))
    out.append(name)
    return [p for p in out if p == PACKAGE or p.startswith(PACKAGE + ".")]


def _member_of_module_classes(modname: str, name: str) -> str | None:
    """A method or attribute named in a module's docstring without its class: the one home
    it has among the classes defined in that module (the base class that defines it)."""
    module = _import(modname)
    if not isinstance(module, types.ModuleType) or "." in name:
        return None
    owners = [c for c in vars(module).values()
              if inspect.isclass(c) and c.__module__ == modname and hasattr(c, name)]
    defining = {}
    for cls in owners:
        for base in cls.__mro__:
            if name in vars(base):
                defining[base] = f"{base.__module__}.{base.__qualname__}.{name}"
                break
    roots = [b for b in defining if not any(o is not b and issubclass(b, o) for o in defining)]
    if len(roots) > 1:       # several classes of the module define it: the module's page
        return modname
    return defining[roots[0]] if roots else None


def _documented(home: str, objects) -> str | None:
    """The home if it has an entry, else its nearest documented owner (class or module):
    a private helper or an undocumented attribute links to where it lives."""
    while home:
        if home in objects:
            return home
        home = home.rpartition(".")[0]
    return None


def missing_reference(app, env, node, contnode):
    if node.get("refdomain") != "py":
        return None
    target = node.get("reftarget", "")
    modname, clsname = node.get("py:module"), node.get("py:class")
    if not target or not (target.startswith(PACKAGE) or (modname or "").startswith(PACKAGE)):
        return None
    domain = env.get_domain("py")
    homes = []
    for path in _candidates(target, modname, clsname):
        obj = _import(path)
        if obj is not _MISSING:
            homes.append(_home(path, obj))
            break
    else:
        if modname:
            homes.append(_member_of_module_classes(modname, target.lstrip(".")))
    if not homes or homes == [None]:
        # a name written without its module (``Class.member``, or a name of another module
        # quoted in a summary table): the one documented object of that name, if only one
        suffix = "." + target.lstrip(".")
        found = [name for name in domain.objects
                 if name.endswith(suffix) and name.startswith(PACKAGE + ".")]
        if len(found) == 1:
            homes.append(found[0])
    for home in homes:
        entry = _documented(home, domain.objects) if home else None
        if entry is not None and entry != target:
            ref = domain.resolve_xref(env, node["refdoc"], app.builder, "obj", entry, node, contnode)
            if ref is not None:
                return ref
    return None


def check_exports(app, env):
    """Every name of every package's ``__all__`` resolves to a documented object."""
    domain = env.get_domain("py")
    for modname in _modules(PACKAGE):
        module = importlib.import_module(modname)
        if not hasattr(module, "__path__"):
            continue
        for name in getattr(module, "__all__", []):
            path = f"{modname}.{name}"
            home = _home(path, getattr(module, name))
            if home is None or home not in domain.objects:
                logger.warning(f"granflow API: {path} (documented as {home}) has no entry: add it to "
                               "the __all__ of the module that defines it", type="granflow",
                               subtype="api")


# --- docstrings --------------------------------------------------------------------------

#: ``|x|`` in a docstring is an absolute value or a norm in a plain-text formula (granflow's
#: docstrings define no reStructuredText substitutions): it is shown as written.
_BARS = re.compile(r"(?<![\\|`])\|(?=[^\s|])([^|\n`]*?[^\s|\\])\|(?![|_`])")


def drop_type_docstring(app, what, name, obj, options, lines):
    """A constant without a ``#:`` comment shows no docstring, not that of its type (``str``,
    ``float``, a class). Runs before numpydoc, which would mangle the type's docstring."""
    if (what in ("data", "attribute") and lines and not inspect.isclass(obj)
            and not inspect.isroutine(obj) and not isinstance(obj, types.ModuleType)
            and inspect.cleandoc("\n".join(lines)) == inspect.getdoc(type(obj))):
        lines[:] = []


def process_docstring(app, what, name, obj, options, lines):
    """Docstrings as the code's readers see them: bars kept, no third-party inherited text."""
    if what in ("method", "attribute", "property") and getattr(obj, "__doc__", None) is None:
        # autodoc shows the docstring of the overridden method; one written for another
        # package's documentation (concurrent.futures.Executor.submit) is not shown here.
        owner_path, _, attr = name.rpartition(".")
        owner = _import(owner_path)
        for base in getattr(owner, "__mro__", ())[1:] if inspect.isclass(owner) else ():
            if attr in vars(base):
                if not base.__module__.startswith(PACKAGE):
                    lines[:] = []
                break
    lines[:] = [_BARS.sub(r"\\|\1\\|", line) for line in lines]


def process_signature(app, what, name, obj, options, signature, return_annotation):
    """A dataclass field with a default factory shows ``= ...``: Python's ``<factory>`` is not
    an expression, and Sphinx cannot parse a signature that holds it."""
    if signature and "<factory>" in signature:
        return signature.replace("<factory>", "..."), return_annotation
    if (what == "method" and getattr(obj, "__doc__", "") is None
            and getattr(obj, "__module__", "").startswith(PACKAGE)):
        # a method without a docstring of its own: its signature, not the one that the first
        # line of the inherited docstring spells (argparse's ``error(message: string)``)
        sig = inspect.signature(obj)
        params = [p for p in sig.parameters.values() if p.name not in ("self", "cls")]
        return str(sig.replace(parameters=params, return_annotation=inspect.Signature.empty)), None
    return None


def builder_inited(app):
    write_pages(Path(app.srcdir))


def setup(app):
    app.connect("builder-inited", builder_inited)
    app.connect("missing-reference", missing_reference)
    app.connect("autodoc-process-docstring", drop_type_docstring, priority=100)
    app.connect("autodoc-process-docstring", process_docstring, priority=600)
    # before numpydoc, which would take the signature line of an inherited docstring
    app.connect("autodoc-process-signature", process_signature, priority=400)
    app.connect("env-check-consistency", check_exports)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
