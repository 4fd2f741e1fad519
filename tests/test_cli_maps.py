"""``navplan maps validate|show|render``: output, messages and exit codes."""

from __future__ import annotations

import json
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import pytest
from map_factory import edge, place_level_doc
from typer.testing import CliRunner

from app.cli import app
from app.data.dataset import DEFAULT_DATA_DIR

BUNDLED = sorted((Path(__file__).resolve().parents[1] / "maps").glob("*.json"))
runner = CliRunner()


def run(*args: str) -> Any:
    return runner.invoke(app, ["maps", *args])


def write(tmp_path: Path, name: str, doc: Any) -> Path:
    path = tmp_path / name
    path.write_text(doc if isinstance(doc, str) else json.dumps(doc))
    return path


@pytest.fixture
def good(tmp_path: Path) -> Path:
    return write(tmp_path, "good.json", place_level_doc())


def test_validate_ok_prints_granularity_and_counts(good: Path) -> None:
    result = run("validate", str(good), *map(str, BUNDLED))
    assert result.exit_code == 0, result.output
    assert f"{good}: OK (place-level, 7 nodes, 15 edges, 2 landmarks)" in result.stdout
    fine = [p for p in BUNDLED if p.stem.endswith("-fine")]
    assert result.stdout.count(": OK (place-level") == 1 + len(BUNDLED) - len(fine)
    assert result.stdout.count(": OK (fine-grained") == len(fine) >= 2
    assert "office-floor-fine.json: OK (fine-grained, 42 nodes, 86 edges, 19 landmarks)" in \
        result.stdout


def test_validate_counts_driven_routes_and_names_one_that_cannot_run(tmp_path: Path) -> None:
    doc = place_level_doc()
    doc["routes"] = [{"plan": "O-1 oor C-1 cf C-1 iol O-3"}]
    ok = run("validate", str(write(tmp_path, "routes.json", doc)))
    assert "OK (place-level, 7 nodes, 15 edges, 1 driven routes, 2 landmarks)" in ok.stdout
    doc["routes"][0]["instruction"] = "go out right and on. the door after the vase"
    said = run("validate", str(write(tmp_path, "said.json", doc)))
    assert "1 driven routes (1 with their instructions), 2 landmarks)" in said.stdout
    doc["routes"].append({"plan": "O-1 oor C-1 cf C-9"})
    bad = run("validate", str(write(tmp_path, "bad.json", doc)))
    assert bad.exit_code == 1
    assert "routes[1].plan: step 2 (C-1 cf C-9) is not an edge of the map" in bad.output


def test_validate_names_a_dangling_edge_an_unknown_behavior_and_a_duplicate_id(
        tmp_path: Path, good: Path) -> None:
    doc = place_level_doc()
    doc["nodes"].append({"id": "C-2", "type": "corridor"})
    doc["edges"].append(edge("C-2", "cf", "C-7"))
    doc["edges"][3]["behavior"] = "teleport"
    bad = write(tmp_path, "bad.json", doc)
    result = run("validate", str(bad), str(good))
    assert result.exit_code == 1
    assert f"{bad}: nodes[7].id: duplicate node id 'C-2' (first at nodes[6])" in result.stderr
    assert f"{bad}: edges[15].target: unknown node 'C-7'" in result.stderr
    assert f"{bad}: edges[3].behavior: unknown behavior 'teleport'" in result.stderr
    assert f"{good}: OK" in result.stdout and "1 of 2 file(s) invalid" in result.stderr
    assert "Traceback" not in result.output


def test_validate_missing_file_and_bad_json(tmp_path: Path) -> None:
    broken = write(tmp_path, "broken.json", "{not json")
    missing = tmp_path / "missing.json"
    result = run("validate", str(broken), str(missing))
    assert result.exit_code == 1
    lines = result.stderr.strip().splitlines()
    assert lines[0].startswith(f"{broken}: (file): not JSON: ")
    assert lines[1] == f"{missing}: (file): no such file"
    assert "Traceback" not in result.output


def test_validate_reports_a_map_that_is_not_an_object(tmp_path: Path) -> None:
    result = run("validate", str(write(tmp_path, "list.json", "[1, 2]")))
    assert result.exit_code == 1 and "(map): a map must be a JSON object" in result.stderr


def test_validate_needs_a_file() -> None:
    assert run("validate").exit_code == 2


def test_show_prints_triplets(good: Path) -> None:
    result = run("show", str(good))
    assert result.exit_code == 0
    lines = result.stdout.splitlines()
    assert lines[0] == "two-halls: place-level, 7 nodes, 15 edges, 2 landmarks"
    body = [line.strip() for line in lines[1:]]
    assert body == sorted(body) and "C-1 cf[vase-l] C-1" in body and len(body) == 15


def test_show_with_start_puts_its_triplets_first_and_prints_paths(good: Path) -> None:
    result = run("show", str(good), "--start", "O-1", "--plan", "oor iol")
    assert result.exit_code == 0, result.output
    lines = [line.strip() for line in result.stdout.splitlines()]
    assert lines[1:3] == ["O-1 ool C-1", "O-1 oor C-1"]
    assert "plan oor iol: 2 consistent path(s)" in lines
    assert lines[-2:] == ["O-1 oor C-1 iol O-2", "O-1 oor C-1 iol O-3"]


def test_show_impossible_plan_names_the_step(good: Path) -> None:
    result = run("show", str(good), "--start", "O-1", "--plan", "oor cf sp")
    assert result.exit_code == 1
    assert result.stderr.strip() == ("error: plan step 2: 'sp' is not possible at C-1 "
                                     "(valid: cf, iol, ior, lt)")


def test_show_unknown_start_and_unknown_behavior(good: Path) -> None:
    result = run("show", str(good), "--start", "Q-1", "--plan", "oor")
    assert result.exit_code == 1
    assert result.stderr.strip() == "error: start node 'Q-1' is not in map 'two-halls'"
    result = run("show", str(good), "--start", "O-1", "--plan", "oor dance")
    assert result.exit_code == 1 and "step 1: unknown behavior 'dance'" in result.stderr


def test_show_plan_without_start_is_a_usage_error(good: Path) -> None:
    result = run("show", str(good), "--plan", "oor")
    assert result.exit_code == 2 and "--plan needs --start" in result.output


def test_show_invalid_map_is_one_line(tmp_path: Path) -> None:
    doc = place_level_doc()
    doc["edges"][0]["target"] = "Z-0"
    doc["edges"][1]["target"] = "Z-1"
    result = run("show", str(write(tmp_path, "bad.json", doc)))
    assert result.exit_code == 1
    assert len(result.stderr.strip().splitlines()) == 1
    assert "edges[0].target: unknown node 'Z-0' (and 1 more" in result.stderr


def test_render_svg_and_png(tmp_path: Path, good: Path) -> None:
    svg = tmp_path / "out.svg"
    result = run("render", str(good), "-o", str(svg), "--start", "O-1", "--plan", "oor lt ior")
    assert result.exit_code == 0, result.output
    assert result.stdout.startswith(f"wrote {svg}")
    root = ET.fromstring(svg.read_text())
    assert root.get("data-goal") == "R-1"
    png = tmp_path / "out.png"
    assert run("render", str(good), "-o", str(png)).exit_code == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_render_errors(tmp_path: Path, good: Path) -> None:
    out = tmp_path / "out.svg"
    result = run("render", str(good), "-o", str(tmp_path / "out.gif"))
    assert result.exit_code == 2 and "must end in .svg or .png" in result.output
    result = run("render", str(good), "-o", str(out), "--start", "Q-1")
    assert result.exit_code == 1 and "start node 'Q-1' is not in map" in result.stderr
    result = run("render", str(good), "-o", str(out), "--start", "O-1", "--plan", "oor oor")
    assert result.exit_code == 1
    assert result.stderr.strip() == ("error: plan step 1: 'oor' is not possible at C-1 "
                                     "(valid: cf, iol, ior, lt)")
    result = run("render", str(tmp_path / "nope.json"), "-o", str(out))
    assert result.exit_code == 1 and result.stderr.strip().endswith("(file): no such file")
    result = run("render", str(good), "-o", str(tmp_path / "no" / "dir" / "x.svg"))
    assert result.exit_code == 1 and "cannot write" in result.stderr
    assert not out.exists()


def test_console_script_validates_bundled_and_dataset_maps() -> None:
    script = Path(sys.executable).parent / "navplan"
    if not script.exists():
        pytest.skip(f"console script not installed at {script}")
    files = [*map(str, BUNDLED), *map(str, sorted((DEFAULT_DATA_DIR / "maps").glob("*.json")))]
    done = subprocess.run([str(script), "maps", "validate", *files], capture_output=True,
                          text=True, timeout=120, check=False)
    assert done.returncode == 0, done.stderr
    assert done.stdout.count(": OK (") == len(files)


def test_validate_prints_warnings_without_failing(good: Path,
                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    import app.cli.maps as cli
    from app.maps.validate import Problem, validate_map

    def with_warning(doc: Any) -> Any:
        report = validate_map(doc)
        report.problems.append(Problem("edges[0]", "unusual but allowed", "warning"))
        return report

    monkeypatch.setattr(cli, "validate_map", with_warning)
    result = run("validate", str(good))
    assert result.exit_code == 0
    assert f"{good}: warning: edges[0]: unusual but allowed" in result.stdout
    assert f"{good}: OK (place-level" in result.stdout
