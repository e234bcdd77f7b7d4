"""Realizability maps: a sweep's records -> a PNG or SVG picture (matplotlib, no GUI).

Two swept params give a grid, the first param across and the second up, one cell per grid
point coloured by verdict and labelled with its compile time; points added by `--refine`
are dots placed between the grid values they split. One swept param gives a line of compile
time against the value, each point coloured by verdict.
"""

from __future__ import annotations

from bisect import bisect_right
from decimal import Decimal
from pathlib import Path
from typing import Any

from tmpdsl.sweep.params import Axis, SweepUsageError
from tmpdsl.sweep.store import Record, replace_atomically

COLOURS = {"realizable": "#4caf50", "unrealizable": "#e53935", "limit": "#ffb300",
           "spec_error": "#9e9e9e", "error": "#424242"}
FORMATS = (".png", ".svg")


def check_plot_request(path: str, swept: list[Axis]) -> None:
    if Path(path).suffix.lower() not in FORMATS:
        raise SweepUsageError(f"--plot {path}: the map is drawn as .png or .svg")
    if len(swept) not in (1, 2):
        raise SweepUsageError(f"--plot needs one or two swept params (with two or more values "
                              f"each), not {len(swept)}")


def _label(record: Record) -> str:
    status = record.get("status")
    seconds = record.get("total_s")
    if status in ("limit", "error"):
        return str(status)
    if not isinstance(seconds, (int, float)):
        return ""
    return f"{seconds:.1f}s" if seconds < 10 else f"{seconds:.0f}s"


def _position(value: Decimal, grid_values: list[Decimal]) -> float:
    """Where a value falls on an axis whose grid values sit at 0, 1, 2, ... (linear in
    between, so a refined point lies between the two cells it splits)."""
    i = bisect_right(grid_values, value) - 1
    if i < 0:
        return 0.0
    if i >= len(grid_values) - 1:
        return float(len(grid_values) - 1)
    low, high = grid_values[i], grid_values[i + 1]
    return i + float((value - low) / (high - low))


def _params(record: Record) -> dict[str, str]:
    params = record.get("params") or {}
    assert isinstance(params, dict)
    return params


def _map(ax: Any, records: list[Record], x: Axis, y: Axis) -> None:
    from matplotlib.patches import Rectangle

    xs = sorted({Decimal(v) for v in x.values})
    ys = sorted({Decimal(v) for v in y.values})
    on_grid = {(Decimal(v1), Decimal(v2)) for v1 in x.values for v2 in y.values}
    for r in records:
        p = _params(r)
        if x.name not in p or y.name not in p:
            continue
        vx, vy = Decimal(p[x.name]), Decimal(p[y.name])
        colour = COLOURS.get(str(r.get("status")), "white")
        px, py = _position(vx, xs), _position(vy, ys)
        if (vx, vy) in on_grid:
            ax.add_patch(Rectangle((px - 0.5, py - 0.5), 1, 1, facecolor=colour,
                                   edgecolor="white", linewidth=1.5))
            ax.text(px, py, _label(r), ha="center", va="center", fontsize=8,
                    color="white" if r.get("status") != "limit" else "black")
        else:
            ax.scatter([px], [py], s=40, color=colour, edgecolors="black", linewidths=0.8,
                       zorder=3)
    ax.set_xlim(-0.5, len(xs) - 0.5)
    ax.set_ylim(-0.5, len(ys) - 0.5)
    ax.set_xticks(range(len(xs)), [str(v) for v in xs])
    ax.set_yticks(range(len(ys)), [str(v) for v in ys])
    ax.set_xlabel(x.name)
    ax.set_ylabel(y.name)


def _line(ax: Any, records: list[Record], x: Axis) -> None:
    points = sorted((Decimal(_params(r)[x.name]), r) for r in records
                    if x.name in _params(r) and isinstance(r.get("total_s"), (int, float)))
    ax.plot([float(v) for v, _ in points], [float(r["total_s"]) for _, r in points],  # type: ignore[arg-type]
            color="#bdbdbd", zorder=1)
    for v, r in points:
        ax.scatter([float(v)], [r["total_s"]], s=36, zorder=2,
                   color=COLOURS.get(str(r.get("status")), "white"), edgecolors="black",
                   linewidths=0.6)
    ax.set_xlabel(x.name)
    ax.set_ylabel("compile time (s)")
    ax.grid(True, alpha=0.3)


def render(records: list[Record], axes: tuple[Axis, ...], suffix: str, title: str = "") -> bytes:
    import io

    import matplotlib
    from matplotlib.figure import Figure
    from matplotlib.patches import Patch

    swept = [a for a in axes if a.swept]
    check_plot_request(f"map{suffix}", swept)
    if len(swept) == 2:
        x, y = swept
        fig = Figure(figsize=(max(4.0, 0.7 * len(x.values) + 2.5),
                              max(3.0, 0.45 * len(y.values) + 1.8)), layout="constrained")
        ax = fig.add_subplot()
        _map(ax, records, x, y)
    else:
        fig = Figure(figsize=(6, 3.5), layout="constrained")
        ax = fig.add_subplot()
        _line(ax, records, swept[0])
    fixed = ", ".join(f"{a.name}={a.values[0]}" for a in axes if not a.swept)
    ax.set_title(" ".join(t for t in (title, f"({fixed})" if fixed else "") if t), fontsize=10)
    present = [s for s in COLOURS if any(r.get("status") == s for r in records)]
    fig.legend(handles=[Patch(color=COLOURS[s], label=s.replace("_", " ")) for s in present],
               loc="outside right upper", fontsize=8, frameon=False)
    out = io.BytesIO()
    with matplotlib.rc_context({"svg.hashsalt": "tmpc-sweep"}):
        if suffix == ".svg":
            fig.savefig(out, format="svg", metadata={"Date": None})
        else:
            fig.savefig(out, format="png", dpi=110, metadata={"Software": None})
    return out.getvalue()


def plot_sweep(records: list[Record], axes: tuple[Axis, ...], path: str, title: str = "") -> None:
    replace_atomically(Path(path), render(records, axes, Path(path).suffix.lower(), title))
