"""Report helpers: the attention heatmap, the position plot and the Table 3 markdown."""

from __future__ import annotations

from pathlib import Path

import pytest

from app.report import (
    PAPER_TABLE3,
    ReportError,
    ResultRow,
    TableError,
    attention_heatmap,
    position_accuracy_plot,
    results_markdown,
)
from app.report.figures import top_columns
from app.report.tables import format_mean_std

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
TRIPLETS = ["O-1 oor C-1", "C-1 cf C-1", "C-1 lt C-2", "C-2 iol R-1", "C-2 cf C-2"]


def run(em: float, f1: float, ed: float, gm: float) -> dict[str, float]:
    return {"EM": em, "F1": f1, "ED": ed, "GM": gm}


def test_attention_heatmap_writes_png(tmp_path: Path) -> None:
    weights = [[0.7, 0.1, 0.1, 0.05, 0.05], [0.1, 0.6, 0.2, 0.05, 0.05],
               [0.0, 0.1, 0.8, 0.1, 0.0], [0.0, 0.0, 0.1, 0.9, 0.0]]
    out = attention_heatmap(TRIPLETS, ["oor", "cf", "lt", "iol"], weights,
                            tmp_path / "fig" / "attention.png", title="test", top_k=4)
    data = out.read_bytes()
    assert data[:8] == PNG_SIGNATURE and len(data) > 5_000


def test_attention_heatmap_shape_errors(tmp_path: Path) -> None:
    with pytest.raises(ReportError, match="2 rows but 1 behaviors"):
        attention_heatmap(TRIPLETS, ["oor"], [[0.2] * 5, [0.2] * 5], tmp_path / "a.png", title="")
    with pytest.raises(ReportError, match="row 0 has 2 weights for 5 triplets"):
        attention_heatmap(TRIPLETS, ["oor"], [[0.5, 0.5]], tmp_path / "a.png", title="")
    with pytest.raises(ReportError, match="at least one decoding step"):
        attention_heatmap(TRIPLETS, [], [], tmp_path / "a.png", title="")


def test_top_columns_picks_peaks_in_step_order() -> None:
    weights = [[0.0, 0.1, 0.9, 0.0], [0.8, 0.1, 0.1, 0.0], [0.1, 0.0, 0.0, 0.9]]
    assert top_columns(weights, 3) == [2, 0, 3]
    assert top_columns(weights, 1) == [2]  # ties on the peak break on the column index


def test_position_accuracy_plot(tmp_path: Path) -> None:
    rows = [{"position": i, "n": 50, "accuracy": 90.0 - 5 * i} for i in range(6)]
    out = position_accuracy_plot({"a": rows, "b": rows[:3]}, tmp_path / "pos.png")
    assert out.read_bytes()[:8] == PNG_SIGNATURE
    with pytest.raises(ReportError, match="at least 100 plans"):
        position_accuracy_plot({"a": rows}, tmp_path / "p.png", min_count=100)
    with pytest.raises(ReportError, match="series 'bad'"):
        position_accuracy_plot({"bad": [{"position": 0}]}, tmp_path / "p.png")


def test_format_mean_std() -> None:
    assert format_mean_std([57.3]) == "57.30"
    assert format_mean_std([50.0, 54.0]) == "52.00 ± 2.83"  # sample std: sqrt(8)
    assert format_mean_std([1.0, 1.2, 1.4], digits=1) == "1.2 ± 0.2"
    with pytest.raises(TableError):
        format_mean_std([])


def test_results_markdown_rows_and_columns() -> None:
    rows = [
        ResultRow("Ablation", "dev", [run(30, 88, 1.5, 30)], paper="ablation", uses_map=False),
        ResultRow("Ablation", "held-out maps", [run(20, 85, 1.9, 20)], paper="ablation",
                  uses_map=False),
        ResultRow("Ours with mask", "dev",
                  [run(50, 90, 1.0, 51), run(52, 91, 0.9, 53), run(54, 92, 0.8, 55)],
                  paper="ours_mask"),
        ResultRow("Ours with mask", "held-out maps", [run(40, 89, 1.2, 40)], paper="ours_mask"),
        ResultRow("Our model", "dev", [run(70, 95, 0.5, 70)]),
    ]
    md = results_markdown(rows)
    lines = md.splitlines()
    header = [c.strip() for c in lines[0].strip("|").split("|")]
    assert header[:6] == ["model", "seeds", "dev EM", "dev F1", "dev ED", "dev GM"]
    assert header[6:10] == ["held-out maps EM", "held-out maps F1", "held-out maps ED",
                            "held-out maps GM"]
    assert header[10].startswith("paper test-repeated") and header[11].startswith("paper test-new")
    body = [[c.strip() for c in ln.strip("|").split("|")] for ln in lines[2:5]]
    assert body[0][:3] == ["Ablation", "1", "30.00"]  # no map read: no dagger
    assert body[0][10] == "36.36 / 90.28 / 1.36 / 36.36"
    assert body[1][:6] == ["Ours with mask †", "3", "52.00 ± 2.00", "91.00 ± 1.00",
                           "0.90 ± 0.10", "53.00 ± 2.00"]
    assert body[1][6] == "40.00"
    assert body[1][11] == "38.52 / 88.98 / 1.32 / 38.52"
    assert body[2][0] == "Our model †" and body[2][6:10] == ["–"] * 4 and body[2][10:] == ["–"] * 2
    assert "reconstructed, attribute-free maps" in md
    assert len(lines[1].split("|")) == len(lines[0].split("|"))


def test_results_markdown_errors() -> None:
    with pytest.raises(TableError, match="no result rows"):
        results_markdown([])
    with pytest.raises(TableError, match="missing GM"):
        results_markdown([ResultRow("x", "dev", [{"EM": 1, "F1": 1, "ED": 1}])])
    with pytest.raises(TableError, match="unknown paper row 'nope'"):
        results_markdown([ResultRow("x", "dev", [run(1, 1, 1, 1)], paper="nope")])
    with pytest.raises(TableError, match="appears twice"):
        results_markdown([ResultRow("x", "dev", [run(1, 1, 1, 1)])] * 2)
    with pytest.raises(TableError, match="has no runs"):
        results_markdown([ResultRow("x", "dev", [])])


def test_paper_table_has_all_seven_rows() -> None:
    assert len(PAPER_TABLE3) == 7
    assert PAPER_TABLE3["ours_mask_ordered"][1] == (61.17, 93.54, 0.75, 61.36)
