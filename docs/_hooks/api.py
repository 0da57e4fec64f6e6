"""The documentation build's own checks and docstring clean-up: every public name of acjax,
orchestrator and plants (and of their public submodules) has a docstring (a constant: its
``#:`` comment) and a reference page; Sphinx roles in docstrings render as code."""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import re
from functools import cache
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
#: ``:func:`~a.b.c``` and its kin, as docstrings write cross-references
ROLE = re.compile(r":(?:func|class|meth|mod|data|attr|exc|obj):`(~?)([^`]+)`")


def public_modules() -> list[str]:
    """Every public module: the three packages, acjax's submodules, orchestrator's subpackages
    (but its command line, ``orchestrator.cli``, which is the ``acjax`` command's)."""
    import acjax

    subpackages = sorted(p.parent.name for p in (ROOT / "orchestrator").glob("*/__init__.py")
                         if p.parent.name != "cli")  # fmt: skip
    return ["acjax", *(f"acjax.{s}" for s in acjax.SUBMODULES), "orchestrator",
            *(f"orchestrator.{s}" for s in subpackages), "plants"]  # fmt: skip


#: A module-level assignment: ``NAME = ...`` or ``NAME: TYPE = ...``, and its trailing comment
ASSIGNMENT = re.compile(r"^([A-Za-z_]\w*)\s*(?::[^=\n]+)?=(?!=).*?(?:#:(.*))?$")


@cache
def _comments(package: str) -> dict[str, str]:
    """Every constant's ``#:`` comment in ``package``, by name (the first assignment that has
    one): the comment lines above it, or above the run of assignments it belongs to, and the
    comment after it on its line."""
    found: dict[str, str] = {}
    for path in sorted((ROOT / package).rglob("*.py")):
        block: list[str] = []
        for line in path.read_text().splitlines():
            if line.startswith("#:"):
                block.append(line.removeprefix("#:").strip())
                continue
            m = ASSIGNMENT.match(line)
            if m is None:
                block = []
                continue
            text = " ".join([*block, (m.group(2) or "").strip()]).strip()
            if text:
                found.setdefault(m.group(1), text)
    return found


def constant_comment(module: str, name: str) -> str | None:
    """The ``#:`` comment that documents the constant ``name`` where its package assigns it."""
    return _comments(module.split(".")[0]).get(name)


def _own_doc(obj) -> str | None:
    """``obj``'s own docstring: not a base class's, not a dataclass's generated signature,
    not an instance's class docstring."""
    if inspect.isclass(obj):
        doc = obj.__dict__.get("__doc__")
        if doc and dataclasses.is_dataclass(obj) and doc.startswith(f"{obj.__name__}("):
            return None
    else:
        doc = getattr(obj, "__doc__", None)
        if doc == type(obj).__doc__:
            return None
    return doc.strip() if doc and doc.strip() else None


def _is_documented_object(obj) -> bool:
    """Whether ``obj`` carries its own docstring (a class, a function, a module), rather than
    being a constant documented by a ``#:`` comment."""
    if inspect.isclass(obj) or inspect.isroutine(obj) or inspect.ismodule(obj):
        return True
    return callable(obj) and getattr(obj, "__doc__", None) != type(obj).__doc__


def undocumented() -> list[str]:
    """Every public name with no docstring (a constant: no ``#:`` comment)."""
    missing = []
    for module_name in public_modules():
        module = importlib.import_module(module_name)
        for name in module.__all__:
            obj = getattr(module, name)
            if _is_documented_object(obj):
                ok = _own_doc(obj)
            else:
                ok = constant_comment(module_name, name)
            if not ok:
                missing.append(f"{module_name}.{name}")
    return missing


def reference_gaps(docs: Path) -> list[str]:
    """The public modules no reference page renders (a ``::: MODULE`` line)."""
    text = "\n".join(p.read_text() for p in (docs / "reference").rglob("*.md"))
    return [m for m in public_modules() if not re.search(rf"^::: {re.escape(m)}\s*$", text, re.M)]


def plain_roles(text: str) -> str:
    """Sphinx roles as Markdown code spans: with a ``~``, the last part of the name only."""
    return ROLE.sub(lambda m: f"`{m.group(2).rsplit('.', 1)[-1] if m.group(1) else m.group(2)}`",
                    text)  # fmt: skip


# --- the mkdocs hook --------------------------------------------------------------------


def on_config(config, **kwargs):
    """Refuse to build while a public name has no docstring or a public module no page."""
    from mkdocs.exceptions import PluginError

    import acjax

    acjax.configure()
    problems = [f"no docstring: {name}" for name in undocumented()]
    problems += [f"no reference page renders {m}" for m in reference_gaps(Path(config.docs_dir))]
    if problems:
        raise PluginError("the API reference is incomplete:\n  " + "\n  ".join(problems))
    return config


# --- the griffe extension (mkdocstrings loads it from this file) ------------------------

try:
    import griffe
except ImportError:  # the hook alone needs no griffe
    griffe = None

if griffe is not None:

    class ApiDocs(griffe.Extension):
        """Constants take their ``#:`` comment as docstring; roles render as code."""

        def on_attribute_instance(self, *, node, attr, agent, **kwargs) -> None:
            # inspection gives a constant its type's docstring (tuple's, int's): not its own
            if attr.parent is None or not attr.parent.is_module:
                return  # a class's attributes: its docstring speaks of them
            value = getattr(node, "obj", None)
            comment = constant_comment(attr.parent.path, attr.name)
            if comment:
                attr.docstring = griffe.Docstring(comment, parent=attr)
            elif value is not None and getattr(value, "__doc__", None) == type(value).__doc__:
                attr.docstring = None

        def on_instance(self, *, node, obj, agent, **kwargs) -> None:
            if obj.docstring is not None:
                obj.docstring.value = plain_roles(obj.docstring.value)
