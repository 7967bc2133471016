"""A checked machine as a graph: Graphviz dot or Mermaid, transitions labelled with their conditions."""

from __future__ import annotations

from .checker import LAST_STATE, TERMINATE, Machine


def _edges(machine: Machine) -> list[tuple[str, str, str, int]]:
    """(source, target, label, line) for every change_state, in file order."""
    edges = []
    for name, state in machine.states.items():
        for target, line in state.targets():
            label = line.source.condition_text() if line.conditions else "always"
            edges.append((name, target, label, line.pos.line))
    return edges


def _dot_quote(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def to_dot(machine: Machine) -> str:
    out = ["digraph behaviour {", "  rankdir=LR;", "  node [shape=box, style=rounded];",
           '  __start [shape=point, label=""];']
    for name in machine.states:
        attrs = " peripheries=2" if name == machine.initial else ""
        out.append(f"  {_dot_quote(name)} [label={_dot_quote(name)}{attrs}];")
    specials = {t for _, t, _, _ in _edges(machine) if t in (LAST_STATE, TERMINATE)}
    if LAST_STATE in specials:
        out.append(f'  {_dot_quote(LAST_STATE)} [shape=circle, style=dashed, label="H"];')
    if TERMINATE in specials:
        out.append(f'  {_dot_quote(TERMINATE)} [shape=doublecircle, label="end", width=0.3];')
    out.append(f"  __start -> {_dot_quote(machine.initial)};")
    for source, target, label, line in _edges(machine):
        style = ", style=dashed" if target == LAST_STATE else ""
        out.append(f"  {_dot_quote(source)} -> {_dot_quote(target)} "
                   f"[label={_dot_quote(f'{label} (line {line})')}{style}];")
    out.append("}")
    return "\n".join(out) + "\n"


def _mermaid_label(text: str) -> str:
    # Mermaid transition labels end at a newline and dislike ':' and ';'
    return text.replace(";", ",").replace(":", "=").replace("\n", " ")


def to_mermaid(machine: Machine) -> str:
    ids = {name: f"s{k}" for k, name in enumerate(machine.states)}
    out = ["stateDiagram-v2"]
    for name, ident in ids.items():
        out.append(f'    state "{name}" as {ident}')
    out.append(f"    [*] --> {ids[machine.initial]}")
    for source, target, label, line in _edges(machine):
        text = _mermaid_label(f"{label} (line {line})")
        if target == TERMINATE:
            out.append(f"    {ids[source]} --> [*] : {text}")
        elif target == LAST_STATE:
            out.append(f"    {ids[source]} --> {ids[source]}_H : {text}")
            out.append(f'    state "last_state" as {ids[source]}_H')
        else:
            out.append(f"    {ids[source]} --> {ids[target]} : {text}")
    return "\n".join(out) + "\n"
