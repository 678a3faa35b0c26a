"""What the declared hyperparameters are under each preset, beside the paper's values.

:func:`describe`, :func:`preset_table` and :func:`reference_markdown` read the declarations of
:mod:`geql.config` with the presets' values beside the paper's: what ``geql presets`` prints and
what the hyperparameter reference page (docs/guide/hyperparameters.md) is generated from. They
reach each component's dataclass through the registry's entry points, so this module imports
nothing heavy until one of them is called. It sits above the presets and the registry, so that
:mod:`geql.config`, which every component's parameter dataclass imports, stays a leaf.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from geql import presets, registry
from geql.config import kind_name, param_fields


def constraint_text(metadata: Mapping[str, Any]) -> tuple[str, str]:
    """A field's type and range, as words: ``("an integer", "[0, 1e+09]")``."""
    kind = kind_name(metadata["kind"])
    if metadata["options"] is not None:
        allowed = "one of " + ", ".join(map(str, metadata["options"]))
    elif metadata["interval"] is not None:
        allowed = str(metadata["interval"])
    else:
        allowed = ""
    if metadata["nullable"]:
        allowed = f"{allowed} or None" if allowed else "or None"
    return kind, allowed


@dataclass(frozen=True)
class ParameterRow:
    """One parameter of one component, with its value under a preset and under ``paper``.

    ``value`` is what the component gets under the preset when the preset names no method of
    its own (for an approximator or a standalone agent: what it gets, full stop);
    ``overrides`` are the methods whose ``"<method>.<name>"`` entry sets it otherwise (a shared
    component such as the Q-learning loop: the booster's ``selection_steps``). ``fixed`` says
    whether the preset names the parameter at all (else ``value`` is the declared default).
    """

    kind: str
    component: str
    name: str
    type: str
    allowed: str
    doc: str
    value: Any
    paper: Any
    overrides: tuple[tuple[str, Any], ...] = ()
    fixed: bool = False

    @property
    def default(self) -> Any:
        """``value``: under the ``geql`` preset, what ``make_agent`` gives with no ``preset``."""
        return self.value

    @property
    def differs(self) -> bool:
        """Whether the preset's value (or one of its per-method ones) is not the paper's."""
        return self.value != self.paper or any(v != self.paper for _, v in self.overrides)

    def shown(self) -> str:
        """The preset's value as text, per-method values after it: ``0 (booster: 2000)``."""
        text = format_value(self.value)
        if self.overrides:
            text += " (" + ", ".join(f"{m}: {format_value(v)}" for m, v in self.overrides) + ")"
        return text

    @property
    def constraint(self) -> str:
        """Type and range in one phrase, as the docs and the errors say them."""
        if self.allowed.startswith("one of"):
            return self.allowed
        return f"{self.type} in {self.allowed}" if self.allowed[:1] in "[(" else self.type


def format_value(value: Any) -> str:
    """A parameter value as a user writes it: ``0.2``, ``20000``, ``shared``, ``True``."""
    return f"{value:g}" if isinstance(value, float) else str(value)


def _is_method(component: registry.Component) -> bool:
    """Whether a preset's ``"<name>.<param>"`` keys address this component by its own name."""
    return component.kind == "approximator" or registry.standalone_agent(component.name) is not None


def _rows(component: registry.Component, cls: type, bundle_name: str) -> list[ParameterRow]:
    """Every parameter of ``component`` (its dataclass ``cls``) under preset ``bundle_name``."""
    bundle, paper = presets.preset(bundle_name), presets.preset("paper")
    rows = []
    for name, f in param_fields(cls).items():
        def_value = f.default
        if _is_method(component):
            own = presets.for_method(bundle, component.name)
            value, overrides, fixed = own.get(name, def_value), (), name in own
            paper_value = presets.for_method(paper, component.name).get(name, def_value)
        else:
            value, fixed = bundle.get(name, def_value), name in bundle
            overrides = tuple(
                (key.split(".", 1)[0], v)
                for key, v in bundle.items()
                if "." in key and key.split(".", 1)[1] == name
            )
            fixed = fixed or bool(overrides)
            paper_value = paper.get(name, def_value)
        kind, allowed = constraint_text(f.metadata)
        rows.append(
            ParameterRow(
                component.kind,
                component.name,
                name,
                kind,
                allowed,
                f.metadata["doc"],
                value,
                paper_value,
                overrides,
                fixed,
            )
        )
    return rows


def _components() -> list[tuple[registry.Component, type]]:
    """Every registered component that takes parameters, with its parameter dataclass."""
    found = []
    for kind in ("approximator", "explorer", "agent", "featurizer"):
        for name in registry.names(kind):
            component = registry.get(kind, name)
            cls = component.params_class()
            if cls is not None:
                found.append((component, cls))
    return found


def describe(cls: type, preset: str = presets.DEFAULT_PRESET) -> list[ParameterRow]:
    """Every parameter of the dataclass ``cls``, with its effective default and the paper's.

    The value is the one ``make_agent`` gives when no ``preset`` is passed (the ``geql``
    preset's, or ``preset``'s when given), with the ``paper`` preset's beside it (each row's
    ``differs`` says where they part); a parameter the preset does not name has its declared
    default, which is Algorithm 1's. ``cls`` is read as the first registered component using it
    (an unregistered dataclass as a shared one: the preset's plain values).
    """
    for component, own in _components():
        if own is cls:
            return _rows(component, cls, preset)
    loose = registry.Component("parameters", cls.__name__, "", "")
    return _rows(loose, cls, preset)


def preset_table(name: str, every: bool = False) -> list[ParameterRow]:
    """The settings preset ``name`` fixes, per component, each beside the paper's value.

    ``name`` is a public preset or an archived one (``"archive:geql-v1"``, or its bare name);
    ``every=True`` lists the parameters it leaves at their declared defaults as well. A
    parameter several components take (``gamma``) has a row for each.
    """
    canonical = presets.canonical_name(name)
    rows = [r for c, cls in _components() for r in _rows(c, cls, canonical)]
    return rows if every else [r for r in rows if r.fixed]


def format_preset_table(name: str, every: bool = False) -> str:
    """:func:`preset_table` as plain text, one block per component: ``geql presets NAME``."""
    canonical = presets.canonical_name(name)
    component = registry.get("preset", canonical)
    shown = presets.ARCHIVE_PREFIX + canonical if component.archived else canonical
    lines = [f"preset {shown}: {component.summary}", "", "  (* differs from the paper's value)"]
    rows = preset_table(canonical, every)
    width = max((len(r.name) for r in rows), default=10)
    value_width = max((len(r.shown()) for r in rows), default=5)
    current = None
    for row in rows:
        if (row.kind, row.component) != current:
            current = (row.kind, row.component)
            lines += ["", f"{row.kind} {row.component}"]
            lines.append(f"  {'parameter':<{width}}  {'value':<{value_width}}  paper")
        mark = "*" if row.differs else " "
        lines.append(
            f"{mark} {row.name:<{width}}  {row.shown():<{value_width}}  {format_value(row.paper)}"
        )
    return "\n".join(lines)


def reference_markdown() -> str:
    """The hyperparameter reference page (docs/guide/hyperparameters.md), from the declarations.

    One table per component: each parameter's type, range and meaning, the paper preset's
    value and each public preset's beside it (bold where it is not the paper's).
    """
    names = [n for n in registry.names("preset") if n != "paper"]
    tables = {n: preset_table(n, every=True) for n in names}
    lines = [
        "# Hyperparameter reference",
        "",
        "<!-- Generated by scripts/docs_reference.py from geql.reference.reference_markdown(): "
        "do not edit; tests/test_presets_archive.py fails when it differs. -->",
        "",
        "Every parameter each component declares (its dataclass, read through "
        "`geql.registry`), with the paper's value and each public preset's beside it; a value "
        "in bold differs from the paper's, and `0 (booster: 2000)` is a value the preset sets "
        "for one method only. A preset's full table is also `geql presets NAME` or "
        "`geql.reference.preset_table(NAME)`; [Choosing a preset](presets.md) says which to use. "
        "Keyword arguments to `make_agent`, `geql train --set KEY=VALUE` and a spec's "
        "`agent_kwargs` override single values.",
        "",
        "Presets: "
        + "; ".join(f"`{n}`: {registry.get('preset', n).summary}" for n in registry.names("preset"))
        + ".",
    ]
    header = "| parameter | type | range | meaning | `paper` | " + " | ".join(
        f"`{n}`" for n in names
    )
    rule = "|---|---|---|---|---:|" + "---:|" * len(names)
    current = None
    for index, paper_row in enumerate(tables[names[0]]):
        if (paper_row.kind, paper_row.component) != current:
            current = (paper_row.kind, paper_row.component)
            lines += ["", f"## {paper_row.kind.capitalize()} `{paper_row.component}`", ""]
            lines += [header + " |", rule]
        cells = []
        for n in names:
            row = tables[n][index]
            text = f"`{row.shown()}`"
            cells.append(f"**{text}**" if row.differs else text)
        doc = paper_row.doc.replace("|", "\\|")
        allowed = paper_row.allowed.replace("|", "\\|") or "any"
        lines.append(
            f"| `{paper_row.name}` | {paper_row.type} | {allowed} | {doc} | "
            f"`{format_value(paper_row.paper)}` | " + " | ".join(cells) + " |"
        )
    return "\n".join(lines) + "\n"
