"""Sphinx hooks that let the API reference build in nitpicky mode without hiding stale names.

- :func:`resolve_reference`: a docstring or type hint names an object where it is
  defined (``glasscore.io.scan.Scan``, or ``Scan`` inside :mod:`glasscore.building`);
  the site documents it where users import it from (``glasscore.io.Scan``). The hook
  links the reference there. A name that exists in the code but is not on the site (a
  stage module such as ``glasscore.physics.walls``) is shown as text; a name that does
  not exist at all is left unresolved, and the build fails on its warning.
- napoleon runs on functions, classes and modules only (:func:`skip_napoleon_for_attributes`).
- a dataclass field's ``default_factory`` shows as ``...`` in a signature, which Sphinx
  can parse, instead of ``<factory>``, which it cannot.
- ``glasscore-api-summary`` writes the table of the names ``glasscore`` exports, each
  linked to its page, from ``glasscore.__all__``.
"""

from __future__ import annotations

import importlib
import inspect
import re
import sys
from typing import Any

from docutils import nodes
from docutils.statemachine import StringList
from sphinx.application import Sphinx
from sphinx.util import logging
from sphinx.util.docutils import SphinxDirective
from sphinx.util.nodes import make_refnode

logger = logging.getLogger(__name__)

#: The package whose names the hook vouches for; other packages' names (numpy, Path)
#: are let through by conf.py's ``nitpick_ignore_regex``.
PACKAGE = "glasscore"


def _resolve(dotted: str) -> tuple[bool, Any]:
    """(found, object) for a dotted name: the longest importable module, then attributes."""
    parts = dotted.split(".")
    for cut in range(len(parts), 0, -1):
        try:
            obj: Any = importlib.import_module(".".join(parts[:cut]))
        except ImportError:
            continue
        for attr in parts[cut:]:
            if hasattr(obj, attr):
                obj = getattr(obj, attr)
            elif inspect.isclass(obj) and attr in _fields(obj):
                obj = None  # a dataclass field without a default, or an annotated slot
            else:
                return False, None
        return True, obj
    return False, None


def _fields(cls: type) -> set[str]:
    names: set[str] = set()
    for klass in cls.__mro__:
        names |= set(getattr(klass, "__dataclass_fields__", {}))
        names |= set(getattr(klass, "__annotations__", {}))
    return names


def _is_named(obj: Any) -> bool:
    # objects that have one identity wherever they are imported (not 0.5 or "log")
    return inspect.isclass(obj) or inspect.isfunction(obj) or inspect.ismodule(obj)


def _documented_names(env: Any) -> dict[int, str]:
    """id(object) -> the shortest name the site documents it under."""
    cache: dict[int, str] | None = getattr(env, "_glasscore_documented", None)
    if cache:
        return cache
    index: dict[int, str] = {}
    for name in sorted(env.get_domain("py").objects, key=len, reverse=True):
        found, obj = _resolve(name)
        if found and _is_named(obj):
            index[id(obj)] = name
    env._glasscore_documented = index
    return index


def _scopes(node: nodes.Element) -> list[str]:
    """Module names in which a bare name of this reference may be looked up."""
    scopes = []
    module, cls = node.get("py:module"), node.get("py:class")
    if module:
        if cls:
            scopes.append(f"{module}.{cls}")
        scopes.append(module)
    # the module of the object whose docstring holds the reference: a function
    # re-exported by a package names its own module's neighbours
    match = re.search(r"docstring of ([\w.]+)", str(node.source or ""))
    if match:
        parts = match.group(1).split(".")
        for cut in range(len(parts), 0, -1):
            found, obj = _resolve(".".join(parts[:cut]))
            if found and _is_named(obj):
                home = obj.__name__ if inspect.ismodule(obj) else obj.__module__
                if home in sys.modules:
                    scopes.append(home)
                if inspect.isclass(obj):
                    scopes.append(f"{obj.__module__}.{obj.__qualname__}")
                break
    return scopes


def resolve_reference(app: Sphinx, env: Any, node: nodes.Element,
                      contnode: nodes.Element) -> nodes.Node | None:
    if node.get("refdomain") != "py":
        return None
    target = node["reftarget"].lstrip(".~")
    tries = [target] + [f"{scope}.{target}" for scope in _scopes(node)]
    index = _documented_names(env)
    domain = env.get_domain("py")
    for dotted in tries:
        found, obj = _resolve(dotted)
        if not found:
            continue
        parts = dotted.split(".")
        # the nearest documented owner: the object itself, or its class for an attribute
        for cut in range(len(parts), 0, -1):
            ok, owner = _resolve(".".join(parts[:cut]))
            if ok and _is_named(owner) and id(owner) in index:
                name = ".".join([index[id(owner)], *parts[cut:]])
                entry = domain.objects.get(name)
                if entry is not None:
                    return make_refnode(app.builder, node["refdoc"], entry.docname,
                                        entry.node_id, contnode, name)
                break
        module = getattr(obj, "__module__", None) or getattr(obj, "__name__", "")
        if dotted.startswith(PACKAGE + ".") or str(module).startswith(PACKAGE):
            return contnode  # real, but not on the site: text, no warning
    return None


def skip_napoleon_for_attributes(app: Sphinx) -> None:
    """Run napoleon on functions, classes and modules only.

    The one-line ``#:`` comments of settings and constants are prose; napoleon reads an
    attribute's first ``text: more`` as "type: description" and would turn the text
    before the colon into a reference to a type of that name.
    """
    listeners = app.events.listeners["autodoc-process-docstring"]
    for listener in list(listeners):
        if getattr(listener.handler, "__module__", "") != "sphinx.ext.napoleon":
            continue
        listeners.remove(listener)

        def wrapped(app: Sphinx, what: str, name: str, obj: Any, options: Any,
                    lines: list[str], _napoleon: Any = listener.handler) -> None:
            if what not in ("attribute", "data", "property"):
                _napoleon(app, what, name, obj, options, lines)

        app.connect("autodoc-process-docstring", wrapped, priority=listener.priority)


def factory_defaults(app: Sphinx, what: str, name: str, obj: Any, options: Any,
                     signature: str | None, return_annotation: str | None
                     ) -> tuple[str | None, str | None]:
    if signature:
        signature = re.sub(r"=(\s*)<factory>", r"=\1...", signature)
    return signature, return_annotation


def parse_rst(directive: SphinxDirective, lines: list[str], source: str) -> list[nodes.Node]:
    """Parse reStructuredText lines in place of a directive, in a Markdown page too.

    A directive's nested content is read by the page's own parser; on a MyST page the
    lines go through MyST's ``eval-rst``, which reads them as reStructuredText.
    """
    if directive.env.doc2path(directive.env.docname).suffix == ".md":
        lines = ["```{eval-rst}", *lines, "```"]
    box = nodes.container()
    directive.state.nested_parse(StringList(lines, source=source), directive.content_offset,
                                 box)
    return list(box.children)


class ApiSummaryDirective(SphinxDirective):
    """A table of ``glasscore.__all__``: each name linked to its documented home, and the
    first sentence of its docstring (references there as text: they are checked, and
    linked, on the name's own page)."""

    def run(self) -> list[nodes.Node]:
        import glasscore

        lazy: dict[str, str] = glasscore._LAZY
        lines = [".. list-table::", "   :widths: 30 70", ""]
        for name in glasscore.__all__:
            home = lazy.get(name)
            if home is None:
                logger.warning(f"glasscore.{name} is in __all__ but not in _LAZY",
                               location=self.get_location())
                continue
            obj = getattr(glasscore, name)
            para = " ".join((inspect.getdoc(obj) or "").split("\n\n")[0].split())
            summary = re.split(r"(?<=\.)\s", para, maxsplit=1)[0]
            summary = re.sub(r":\w+:`~?([^`<]*?)(?: <[^>]+>)?`", r"``\1``", summary)
            role = "class" if inspect.isclass(obj) else "func"
            lines += [f"   * - :py:{role}:`~{home}.{name}`", f"     - {summary}"]
        return parse_rst(self, lines, "glasscore/__init__.py")


def setup(app: Sphinx) -> dict[str, Any]:
    app.connect("builder-inited", skip_napoleon_for_attributes)
    app.connect("missing-reference", resolve_reference)
    app.connect("autodoc-process-signature", factory_defaults)
    app.add_directive("glasscore-api-summary", ApiSummaryDirective)
    return {"version": "1", "parallel_read_safe": True, "parallel_write_safe": True}
