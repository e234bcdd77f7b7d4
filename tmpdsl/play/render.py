"""Drawing a simulated play: (spec, graph, game, Trace) -> PNG or GIF bytes (matplotlib, Agg).

The PNG shows the workspace (bounds, regions with their grids, obstacles), the roadmap, the
robot's path over the whole play (along the edges' motions) and each agent's cells over
time, fading from its start to its end. The GIF animates the same play, one frame per round,
written with matplotlib's PillowWriter. No pyplot global state, no display needed.

For a GR(1) objective (several goals, recurrence, fairness) the PNG also marks where the
robot was when each goal held (one marker style per goal, its count in the legend) and its
caption tallies the goals; each GIF frame's caption names the goals holding in that round
and the controller's memory (the goal it pursues).
"""

from __future__ import annotations

import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from tmpdsl import model
from tmpdsl.game.game import Game, State
from tmpdsl.motion.graph import PlacementGraph
from tmpdsl.motion.plot import draw_workspace
from tmpdsl.play.simulate import Trace, goals_holding
from tmpdsl.verify.common import describe_memory

AGENT_COLOURS = ("#d62728", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#17becf")
GOAL_MARKERS = (("*", "#1f77b4"), ("P", "#bcbd22"), ("X", "#17becf"), ("D", "#7f7f7f"))


def _agent_xy(game: Game, state: State) -> list[tuple[str, float, float]]:
    out = []
    for m in game.members:
        if m.col is None or m.row is None or m.region is None:
            continue
        x, y = game.geometry.cell_xy(m.region, state[m.col], state[m.row])
        out.append((m.name, x, y))
    return out


def _robot_track(game: Game, trace: Trace) -> list[tuple[float, float]]:
    """The robot's (x, y) through the play: each round's motion, or its place when it stays."""
    pts: list[tuple[float, float]] = []
    for r in trace.rounds:
        here = game.geometry.place_xy[r.state[game.at]]
        if not pts:
            pts.append(here)
        if r.path:
            pts.extend((c[0], c[1]) for c in r.path)
        else:
            pts.append(here)
    return pts


def _base_axes(spec: model.Spec, graph: PlacementGraph, size: float = 8.0,
               highlight: Sequence[tuple[float, float]] = ()) -> tuple[Any, Any]:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.collections import LineCollection
    from matplotlib.figure import Figure
    from matplotlib.patches import Rectangle

    b = spec.workspace.bounds
    aspect = b.height / b.width if b.width > 0 else 1.0
    fig = Figure(figsize=(size, max(2.5, min(size, size * aspect)) + 0.7))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    ax.set_aspect("equal")
    pad = 0.03 * max(b.width, b.height)
    ax.set_xlim(b.x0 - pad, b.x1 + pad)
    ax.set_ylim(b.y0 - pad, b.y1 + pad)
    ax.add_patch(Rectangle((b.x0, b.y0), b.width, b.height, fill=False, lw=1.2, ec="black"))
    draw_workspace(ax, spec.workspace)
    edges = [[(c[0], c[1]) for c in e.path] for e in graph.edges]
    ax.add_collection(LineCollection(edges, colors="#bbbbbb", linewidths=0.6, zorder=2))
    xs = [n.pose[0] for n in graph.nodes]
    ys = [n.pose[1] for n in graph.nodes]
    ax.scatter(xs, ys, s=6, c="#888888", zorder=3)
    for n in graph.nodes:
        if n.named:
            ax.annotate(n.name, (n.pose[0], n.pose[1]), fontsize=7, xytext=(3, 3),
                        textcoords="offset points", zorder=6)
    if highlight:  # places to point out (the places an agent blocks, for `tmpc explain`)
        ax.scatter([p[0] for p in highlight], [p[1] for p in highlight], s=160, facecolors="none",
                   edgecolors="#d62728", linewidths=2.0, zorder=9, label="blocked")
    return fig, ax


def _title(spec: model.Spec, trace: Trace, game: Game | None = None) -> str:
    title = (f"{spec.name}: {trace.env} environment, seed {trace.seed}, "
             f"{len(trace.rounds) - 1} rounds: {trace.outcome}")
    if game is not None and game.is_gr1:
        tally = _goal_rounds(game, trace)
        title += "\n" + ", ".join(f"{name} held {len(ks)}x" for name, ks in tally.items())
    return title


def _goal_rounds(game: Game, trace: Trace) -> dict[str, list[int]]:
    """Each goal of a GR(1) objective -> the rounds in which it holds."""
    objective = game.objective()
    out: dict[str, list[int]] = {g.name: [] for g in objective.recurrence + objective.reach}
    for k, r in enumerate(trace.rounds):
        for name in goals_holding(game, r.state):
            out[name].append(k)
    return out


def _mark_goals(ax: Any, game: Game, trace: Trace) -> None:
    """Where the robot was when each goal held (GR(1) objectives)."""
    for j, (name, ks) in enumerate(_goal_rounds(game, trace).items()):
        if not ks:
            continue
        marker, colour = GOAL_MARKERS[j % len(GOAL_MARKERS)]
        pts = [game.geometry.place_xy[trace.rounds[k].state[game.at]] for k in ks]
        ax.plot([p[0] for p in pts], [p[1] for p in pts], marker, color=colour, ms=11,
                mec="black", mew=0.6, zorder=9, linestyle="none", label=f"{name} ({len(ks)}x)")


def render_png(spec: model.Spec, graph: PlacementGraph, game: Game, trace: Trace, *,
               dpi: int = 110, highlight: Sequence[tuple[float, float]] = ()) -> bytes:
    """The whole play in one picture (`highlight`: points ringed in red)."""
    import io

    fig, ax = _base_axes(spec, graph, highlight=highlight)
    track = _robot_track(game, trace)
    if track:
        ax.plot([p[0] for p in track], [p[1] for p in track], "-", color="#2ca02c", lw=2.0,
                zorder=7, label="robot")
        ax.plot([track[0][0]], [track[0][1]], "o", color="#2ca02c", ms=7, zorder=8)
        ax.plot([track[-1][0]], [track[-1][1]], "s", color="#2ca02c", ms=7, zorder=8)
    count = max(1, len(trace.rounds) - 1)
    for k, r in enumerate(trace.rounds):
        for j, (name, x, y) in enumerate(_agent_xy(game, r.state)):
            colour = AGENT_COLOURS[j % len(AGENT_COLOURS)]
            ax.plot([x], [y], "o", color=colour, alpha=0.15 + 0.85 * k / count, ms=6, zorder=7,
                    label=name if k == 0 else None)
    for j, m in enumerate(n for n in game.members if n.col is not None):
        pts = _agent_tracks(game, trace).get(m.name, [])
        if len(pts) > 1:
            ax.plot([p[0] for p in pts], [p[1] for p in pts], ":",
                    color=AGENT_COLOURS[j % len(AGENT_COLOURS)], lw=1.0, zorder=6)
    if game.is_gr1:
        _mark_goals(ax, game, trace)
    ax.set_title(_title(spec, trace, game), fontsize=9)
    handles, _ = ax.get_legend_handles_labels()
    if handles:  # beside the plot, never over the workspace's labels
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, metadata={"Software": None}, bbox_inches="tight",
                pad_inches=0.05)
    return buf.getvalue()


def _agent_tracks(game: Game, trace: Trace) -> dict[str, list[tuple[float, float]]]:
    tracks: dict[str, list[tuple[float, float]]] = {}
    for r in trace.rounds:
        for name, x, y in _agent_xy(game, r.state):
            tracks.setdefault(name, []).append((x, y))
    return tracks


def render_gif(spec: model.Spec, graph: PlacementGraph, game: Game, trace: Trace, *,
               dpi: int = 80, fps: int = 3, highlight: Sequence[tuple[float, float]] = ()) -> bytes:
    """The play animated, one frame per round (matplotlib's PillowWriter)."""
    from matplotlib.animation import PillowWriter

    fig, ax = _base_axes(spec, graph, size=6.0, highlight=highlight)
    (robot_line,) = ax.plot([], [], "-", color="#2ca02c", lw=2.0, zorder=7)
    (robot_dot,) = ax.plot([], [], "o", color="#2ca02c", ms=9, zorder=8)
    agents = [m for m in game.members if m.col is not None]
    dots = [ax.plot([], [], "o", color=AGENT_COLOURS[j % len(AGENT_COLOURS)], ms=9, zorder=8)[0]
            for j in range(len(agents))]
    title = ax.set_title("", fontsize=9)
    fig.tight_layout()  # frames keep one size, so a layout instead of a tight bounding box
    writer = PillowWriter(fps=fps)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "play.gif"
        with writer.saving(fig, str(out), dpi):
            track: list[tuple[float, float]] = []
            for k, r in enumerate(trace.rounds):
                here = game.geometry.place_xy[r.state[game.at]]
                if not track:
                    track.append(here)
                robot_line.set_data([p[0] for p in track], [p[1] for p in track])
                robot_dot.set_data([here[0]], [here[1]])
                for dot, (_, x, y) in zip(dots, _agent_xy(game, r.state)):
                    dot.set_data([x], [y])
                last = k == len(trace.rounds) - 1
                caption = (f"{spec.name}: round {k}" + (f" ({trace.outcome})" if last else "")
                           + (f"  {game.robot_moves[r.move].label}" if r.move is not None else ""))
                if game.is_gr1 or r.memory is not None:
                    held = goals_holding(game, r.state) if game.is_gr1 else []
                    caption += "\n" + ("goals: " + ", ".join(held) if held else "no goal holds")
                    if r.memory is not None:
                        caption += f"; memory {describe_memory(game, r.memory)}"
                title.set_text(caption)
                writer.grab_frame()
                if r.path:
                    track.extend((c[0], c[1]) for c in r.path)
                else:
                    track.append(here)
        return out.read_bytes()


def render_trace(spec: model.Spec, graph: PlacementGraph, game: Game, trace: Trace,
                 suffix: str, highlight: Sequence[tuple[float, float]] = ()) -> bytes:
    """PNG or GIF bytes by file suffix (".png" / ".gif")."""
    if suffix.lower() == ".gif":
        return render_gif(spec, graph, game, trace, highlight=highlight)
    if suffix.lower() == ".png":
        return render_png(spec, graph, game, trace, highlight=highlight)
    raise ValueError(f"cannot render to {suffix!r}: use .png or .gif")


__all__ = ["render_gif", "render_png", "render_trace"]
