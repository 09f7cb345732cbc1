"""Drawing skill graphs: a unicode tree for terminals, DOT text, and a PNG (matplotlib).

None of this needs the skill registry, torch or a simulator: a graph can be drawn straight from
its JSON.
"""

from __future__ import annotations

from pathlib import Path

import networkx as nx

from skillgraph.graph import SkillGraph


def _label(g: SkillGraph, n: str) -> str:
    inv = g.node(n)
    text = f"[{n}] {inv}"
    if inv.alternatives:
        text += "  (else " + " | ".join(map(str, inv.alternatives)) + ")"
    return text


def tree(g: SkillGraph, statuses: dict[str, str] | None = None) -> str:
    """Unicode tree in execution order; a node with several parents is shown under its first and
    referenced (``↑ nK``) under the others, so a DAG prints without duplication."""
    statuses = statuses or {}
    order = g.order()
    shown: set[str] = set()
    lines: list[str] = []

    def mark(n: str) -> str:
        return f"{statuses[n]} " if n in statuses else ""

    def walk(n: str, prefix: str, last: bool, root: bool) -> None:
        branch = "" if root else ("└── " if last else "├── ")
        if n in shown:
            lines.append(f"{prefix}{branch}↑ {n}")
            return
        shown.add(n)
        lines.append(f"{prefix}{branch}{mark(n)}{_label(g, n)}")
        kids = g.successors(n)
        ext = "" if root else ("    " if last else "│   ")
        for i, k in enumerate(kids):
            walk(k, prefix + ext, i == len(kids) - 1, False)

    for n in order:
        if not g.predecessors(n):
            walk(n, "", True, True)
    return "\n".join(lines)


def to_dot(g: SkillGraph) -> str:
    """Graphviz DOT text; data edges dashed and labelled."""
    out = ["digraph skillgraph {", "  rankdir=LR;", '  node [shape=box, style=rounded, fontname="Helvetica"];']
    for n in g.order():
        label = _label(g, n).replace('"', r"\"")
        out.append(f'  "{n}" [label="{label}"];')
    for e in g.edges():
        attrs = ['style=dashed', f'label="{e.label}"'] if e.kind == "data" else []
        out.append(f'  "{e.src}" -> "{e.dst}"' + (f" [{', '.join(attrs)}]" if attrs else "") + ";")
    out.append("}")
    return "\n".join(out)


def draw_png(g: SkillGraph, path: str | Path, title: str = "") -> Path:
    """Draw the graph left to right by topological generation and save a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    gens = list(nx.topological_generations(g.g))
    pos = {}
    for x, gen in enumerate(gens):
        for y, n in enumerate(sorted(gen, key=g._idx)):
            pos[n] = (x, -(y - (len(gen) - 1) / 2))
    width = max(4.0, 3.2 * len(gens))
    height = max(2.0, 1.2 * max(len(gen) for gen in gens))
    fig, ax = plt.subplots(figsize=(width, height))
    order_edges = [(e.src, e.dst) for e in g.edges() if e.kind == "order"]
    data_edges = [(e.src, e.dst) for e in g.edges() if e.kind == "data"]
    nx.draw_networkx_edges(g.g, pos, edgelist=order_edges, ax=ax, arrows=True, node_size=4000)
    nx.draw_networkx_edges(g.g, pos, edgelist=data_edges, ax=ax, style="dashed", arrows=True,
                           node_size=4000, edge_color="tab:blue")
    for n, (x, y) in pos.items():
        inv = g.node(n)
        text = f"{inv.skill}\n" + "\n".join(f"{k}={v}" for k, v in inv.params.items())
        if inv.alternatives:
            text += "\nelse " + ", ".join(a.skill for a in inv.alternatives)
        ax.text(x, y, text, ha="center", va="center", fontsize=9,
                bbox=dict(boxstyle="round,pad=0.5", fc="#eef3fb", ec="#3b6db3"))
    ax.set_xlim(-0.7, len(gens) - 0.3)
    ax.set_ylim(min(p[1] for p in pos.values()) - 0.7, max(p[1] for p in pos.values()) + 0.7)
    ax.axis("off")
    if title:
        ax.set_title(title)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp.png")
    fig.savefig(tmp, dpi=110, bbox_inches="tight")
    plt.close(fig)
    tmp.replace(path)
    return path
