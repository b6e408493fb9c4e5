"""Sphinx directives that write the presets' tables from glasscore/params.py at build time.

``glasscore-presets`` lists the presets (name, method, one line of what it is for) and
``glasscore-settings`` every setting: its dotted name, unit, meaning and value in each
preset, one table per section. Both read only what ``glasscore presets`` reads
(``PRESETS``, ``PRESET_DOCS``, ``SETTING_DOCS``, ``METHOD_SECTIONS``), so the page cannot
drift from the code. A setting without a description, a description without a setting,
or a preset without its line is a warning, and the site's build treats warnings as errors.
"""

from __future__ import annotations

import dataclasses
import enum
from typing import Any

from docutils import nodes
from glasscore_autodoc import parse_rst
from sphinx.application import Sphinx
from sphinx.util import logging
from sphinx.util.docutils import SphinxDirective

from glasscore import params as gp

logger = logging.getLogger(__name__)


def _value(v: Any) -> str:
    if isinstance(v, enum.Enum):
        v = v.value
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return f"{v:_}" if abs(v) >= 10_000 else str(v)
    return str(v)


def _cell(text: str) -> str:
    # one line of a list-table cell; a literal keeps units such as m^2 as written
    return text.replace("|", "\\|") if text else ""


def _first_line(doc: str | None) -> str:
    return " ".join((doc or "").strip().split("\n\n")[0].split())


class _Base(SphinxDirective):
    has_content = False

    def _parse(self, lines: list[str]) -> list[nodes.Node]:
        return parse_rst(self, lines, "glasscore/params.py")

    def _warn(self, message: str) -> None:
        logger.warning(message, location=self.get_location(), type="glasscore",
                       subtype="presets")


class PresetsDirective(_Base):
    """The table of presets: name, method, what it is for."""

    def run(self) -> list[nodes.Node]:
        lines = [".. list-table::", "   :header-rows: 1", "   :widths: 20 15 65", "",
                 "   * - preset", "     - method", "     - what it is for"]
        for name in gp.preset_names():
            doc = gp.PRESET_DOCS.get(name)
            if doc is None:
                self._warn(f"preset {name!r} has no line in glasscore.params.PRESET_DOCS")
                doc = ""
            method = gp.get_preset(name).pipeline.method.value
            default = " (default)" if name == gp.DEFAULT_PRESET else ""
            lines += [f"   * - ``{name}``{default}", f"     - ``{method}``",
                      f"     - {_cell(doc)}"]
        return self._parse(lines)


class SettingsDirective(_Base):
    """Every setting with its unit, meaning and value in each preset."""

    def run(self) -> list[nodes.Node]:
        names = gp.preset_names()
        trees = {n: gp.to_dict(gp.get_preset(n)) for n in names}
        default = gp.Params()
        documented = set(gp.SETTING_DOCS)
        flat = gp.flat_names(default)
        for missing in sorted(set(flat) - documented):
            self._warn(f"setting {missing} has no entry in glasscore.params.SETTING_DOCS")
        for stale in sorted(documented - set(flat)):
            self._warn(f"SETTING_DOCS names {stale}, which glasscore.params.Params lacks")

        out: list[nodes.Node] = []
        for section in dataclasses.fields(default):
            cls = type(getattr(default, section.name))
            readers = [m.value for m, secs in gp.METHOD_SECTIONS.items()
                       if section.name in secs]
            read_by = (", ".join(f"``{r}``" for r in readers) if readers
                       else "no method (diagnostics only)")
            lines = [f".. rubric:: ``{section.name}``", "",
                     f"{_first_line(cls.__doc__)} Read by the method(s): {read_by}.", "",
                     ".. list-table::", "   :header-rows: 1",
                     f"   :widths: 24 8 40 {' '.join(['7'] * len(names))}", "",
                     "   * - setting", "     - unit", "     - meaning"]
            lines += [f"     - ``{n}``" for n in names]
            for f in dataclasses.fields(cls):
                key = f"{section.name}.{f.name}"
                unit, meaning = gp.SETTING_DOCS.get(key, ("", ""))
                lines += [f"   * - ``{key}``", f"     - {_cell(unit)}",
                          f"     - {_cell(meaning)}"]
                base = trees[gp.DEFAULT_PRESET][section.name][f.name]
                for n in names:
                    v = trees[n][section.name][f.name]
                    # bold where a preset departs from the default preset
                    text = _value(v)
                    lines.append(f"     - **{text}**" if v != base else f"     - {text}")
            out += self._parse(lines)
        return out


def setup(app: Sphinx) -> dict[str, Any]:
    app.add_directive("glasscore-presets", PresetsDirective)
    app.add_directive("glasscore-settings", SettingsDirective)
    return {"version": "1", "parallel_read_safe": True, "parallel_write_safe": True}
