"""Realizability maps from records: the grid for two swept params (cells labelled with their
compile time, refined points between cells), the line for one, PNG and SVG."""

from __future__ import annotations

import re

import pytest

from tmpdsl.sweep.params import SweepUsageError, parse_axis
from tmpdsl.sweep.plot import _position, check_plot_request, render


def record(step: str, clearance: str, status: str, seconds: float, origin: str = "grid"):
    return {"point": f"chef_step={step},clearance={clearance}",
            "params": {"chef_step": step, "clearance": clearance}, "origin": origin,
            "status": status, "total_s": seconds}


AXES = (parse_axis("chef_step=1,2"), parse_axis("clearance=1.4,1.6"), parse_axis("N=10"))
RECORDS = [record("1", "1.4", "realizable", 4.25), record("1", "1.6", "unrealizable", 12.5),
           record("2", "1.4", "limit", 30.0), record("2", "1.6", "error", 0.5),
           record("1", "1.5", "realizable", 3.0, "refine")]


def svg_texts(data: bytes) -> list[str]:
    """The labels matplotlib writes into an SVG (as comments beside the glyph paths)."""
    return re.findall(r"<!-- (.*?) -->", data.decode("utf-8"))


def test_a_grid_map_labels_each_cell_with_its_time_or_verdict():
    data = render(RECORDS, AXES, ".svg", title="kitchen")
    texts = svg_texts(data)
    for label in ("4.2s", "12s", "limit", "error", "chef_step", "clearance", "kitchen (N=10)",
                  "realizable", "unrealizable"):
        assert label in texts, label
    assert "3.0s" not in texts  # a refined point is a dot, not a cell


def test_svg_and_png_are_written():
    assert render(RECORDS, AXES, ".png")[:8] == b"\x89PNG\r\n\x1a\n"
    assert render(RECORDS, AXES, ".svg").lstrip().startswith(b"<?xml")


def test_one_swept_param_is_a_line_of_times():
    axes = (parse_axis("chef_step=1"), parse_axis("clearance=1.4,1.5,1.6"))
    records = [r for r in RECORDS if r["params"]["chef_step"] == "1"]
    texts = svg_texts(render(records, axes, ".svg"))
    assert "compile time (s)" in texts and "clearance" in texts


def test_refined_points_sit_between_the_cells_they_split():
    from decimal import Decimal

    grid = [Decimal("1.2"), Decimal("1.4"), Decimal("1.6")]
    assert _position(Decimal("1.5"), grid) == 1.5
    assert _position(Decimal("1.55"), grid) == pytest.approx(1.75)
    assert _position(Decimal("1.6"), grid) == 2.0


@pytest.mark.parametrize("path, swept, message", [
    ("map.pdf", 2, ".png or .svg"),
    ("map.png", 0, "one or two swept params"),
    ("map.png", 3, "not 3"),
])
def test_maps_need_one_or_two_swept_params_and_an_image_format(path, swept, message):
    axes = [parse_axis(f"p{i}=1,2") for i in range(swept)]
    with pytest.raises(SweepUsageError, match=re.escape(message)):
        check_plot_request(path, axes)
