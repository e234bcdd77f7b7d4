"""The placement-graph stage: checked model -> `PlacementGraph` (nodes = places, edges = moves).

    from tmpdsl.motion import build_placement_graph, plot_graph
    graph = build_placement_graph(spec, cache_dir=None, use_cache=True)
    graph.to_json()                      # the `tmpc graph --json` text
    plot_graph(spec, graph)              # the `tmpc graph --plot` PNG bytes

Modules: `graph` (the plain-data IR), `world` (FCL collision world, exact disc checks, URDF
checks), `urdf` (URDF parsing and kinematics), `roadmap` (OMPL PRM, grid, links; the entry
point), `cache` (on-disk reuse), `plot` (matplotlib). Importing this package is cheap: OMPL,
FCL and matplotlib load only when a graph is built or drawn.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from tmpdsl.motion.plot import plot_graph
    from tmpdsl.motion.roadmap import build_placement_graph

__all__ = ["build_placement_graph", "plot_graph"]


def __getattr__(name: str) -> Any:
    if name == "build_placement_graph":
        from tmpdsl.motion.roadmap import build_placement_graph

        return build_placement_graph
    if name == "plot_graph":
        from tmpdsl.motion.plot import plot_graph

        return plot_graph
    raise AttributeError(f"module 'tmpdsl.motion' has no attribute {name!r}")
