"""Drawing a placement graph: (checked model, PlacementGraph) -> PNG bytes (matplotlib, Agg).

Shows the workspace bounds, regions with their cell grids, obstacles (darker when they have a
height), the graph's edges along their paths, its nodes, and the named places labelled (with
an arrow for their heading). Uses matplotlib's object API with the Agg canvas, so it never
touches pyplot's global state or needs a display; the PNG carries no timestamp.
"""

from __future__ import annotations

import io
import math
from typing import Any

from tmpdsl import model
from tmpdsl.motion.graph import PlacementGraph


def plot_graph(spec: model.Spec, graph: PlacementGraph, *, dpi: int = 120) -> bytes:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.collections import LineCollection
    from matplotlib.figure import Figure
    from matplotlib.patches import Rectangle

    ws = spec.workspace
    b = ws.bounds
    aspect = b.height / b.width if b.width > 0 else 1.0
    fig = Figure(figsize=(9.0, max(3.0, min(9.0, 9.0 * aspect)) + 0.6))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    ax.set_aspect("equal")
    pad = 0.03 * max(b.width, b.height)
    ax.set_xlim(b.x0 - pad, b.x1 + pad)
    ax.set_ylim(b.y0 - pad, b.y1 + pad)
    ax.add_patch(Rectangle((b.x0, b.y0), b.width, b.height, fill=False, lw=1.5, ec="black"))

    draw_workspace(ax, ws)

    paths = [[(c[0], c[1]) for c in e.path] for e in graph.edges]
    ax.add_collection(LineCollection(paths, colors="#2e7d32", linewidths=0.6, alpha=0.55,
                                     zorder=3))
    plain = [n for n in graph.nodes if not n.named]
    named = [n for n in graph.nodes if n.named]
    ax.scatter([n.pose[0] for n in plain], [n.pose[1] for n in plain], s=8, c="#2e7d32",
               zorder=4)
    ax.scatter([n.pose[0] for n in named], [n.pose[1] for n in named], s=36, c="#d84315",
               edgecolors="black", linewidths=0.5, zorder=7)
    facing = {p.name: p.facing for p in spec.robot.places}
    arrow = 0.04 * max(b.width, b.height)
    for n in named:
        x, y, theta = n.pose[0], n.pose[1], n.pose[2]
        if facing.get(n.name) is not None:
            ax.annotate("", xy=(x + arrow * math.cos(theta), y + arrow * math.sin(theta)),
                        xytext=(x, y), zorder=7,
                        arrowprops={"arrowstyle": "->", "color": "#d84315", "lw": 1.0})
        ax.annotate(n.name, (x, y), xytext=(4, 4), textcoords="offset points", fontsize=8,
                    color="#bf360c", zorder=8)

    ax.set_title(f"{spec.name}: {len(graph.nodes)} nodes, {len(graph.edges)} edges",
                 fontsize=10)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    fig.tight_layout()
    out = io.BytesIO()
    # `tight`: labels near the border are never cut off by the figure's edge.
    fig.savefig(out, format="png", dpi=dpi, metadata={"Software": None}, bbox_inches="tight",
                pad_inches=0.05)
    return out.getvalue()


# Grids with more cells than this are drawn as their outline only (the lines would fill it).
MAX_DRAWN_CELLS = 2500


def draw_workspace(ax: Any, ws: model.Workspace) -> None:
    """Regions (with their cell grids), obstacles and their labels on a matplotlib axes;
    shared by `tmpc graph --plot` and `tmpc simulate --render`."""
    from matplotlib import patheffects
    from matplotlib.collections import LineCollection
    from matplotlib.patches import Rectangle

    for region in ws.regions:
        r = region.rect
        ax.add_patch(Rectangle((r.x0, r.y0), r.width, r.height, fc="#cfe8ff", ec="#3a7bd5",
                               lw=1.0, alpha=0.6, zorder=1))
        if region.cells is not None and region.cells[0] * region.cells[1] <= MAX_DRAWN_CELLS:
            cols, rows = region.cells
            grid = [[(r.x0 + i * r.width / cols, r.y0), (r.x0 + i * r.width / cols, r.y1)]
                    for i in range(1, cols)]
            grid += [[(r.x0, r.y0 + j * r.height / rows), (r.x1, r.y0 + j * r.height / rows)]
                     for j in range(1, rows)]
            ax.add_collection(LineCollection(grid, colors="#3a7bd5", linewidths=0.4,
                                             alpha=0.6, zorder=1))
        # In the right half of the workspace a label runs leftwards from the region's right
        # edge, so a region at the workspace's border keeps its label inside the picture.
        right = (r.x0 + r.x1) / 2 > (ws.bounds.x0 + ws.bounds.x1) / 2
        ax.text(r.x1 - 0.02 * r.width if right else r.x0 + 0.02 * r.width,
                r.y1 - 0.02 * r.height, region.name, fontsize=7, color="#1f4e8c", va="top",
                ha="right" if right else "left", zorder=5)

    for ob in ws.obstacles:
        r = ob.rect
        colour = "#555555" if ob.height is None else "#8d6e63"
        ax.add_patch(Rectangle((r.x0, r.y0), r.width, r.height, fc=colour, ec="black",
                               lw=0.8, zorder=2))
        # Name and height on two lines, along the obstacle's long side, outlined so that
        # the part of a label wider than its obstacle stays legible.
        label = ob.name if ob.height is None else f"{ob.name}\n{ob.height:g} m"
        ax.text((r.x0 + r.x1) / 2, (r.y0 + r.y1) / 2, label, fontsize=6, color="white",
                ha="center", va="center", multialignment="center", zorder=6,
                rotation=90 if r.height > r.width else 0,
                path_effects=[patheffects.withStroke(linewidth=1.5, foreground=colour)])

