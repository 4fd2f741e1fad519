"""Fail fast: a model or map store that cannot open stops start-up, in one line, exit 3."""

from __future__ import annotations

import os
import shutil
import socket
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from app.service.main import create_app
from app.service.settings import Settings
from app.service.state import StartupFailed
from service.helpers import wait_ready

ROOT = Path(__file__).resolve().parents[2]
SMALL_MODEL = ROOT / "model_store" / "edge-pointer"


def start_up_error(settings: Settings) -> str:
    """What start-up raised: the real model loader, no test double."""
    with pytest.raises(StartupFailed) as err, TestClient(create_app(settings)):
        pass
    return str(err.value)


def test_a_missing_default_model_names_the_pointer_and_the_setting(
        make_settings: Callable[..., Settings], tmp_path: Path) -> None:
    message = start_up_error(make_settings(model_dir=None, model_store=tmp_path / "empty"))
    assert "NAVPLAN_MODEL_DIR" in message and str(tmp_path / "empty" / "default") in message
    assert "\n" not in message


def test_corrupt_weights_name_the_file_and_the_setting(
        make_settings: Callable[..., Settings], tmp_path: Path) -> None:
    if not SMALL_MODEL.is_dir():
        pytest.skip(f"{SMALL_MODEL} is not in this checkout")
    model = tmp_path / "broken-model"
    shutil.copytree(SMALL_MODEL, model)
    with (model / "weights.pt").open("r+b") as f:
        f.seek(1000)
        f.write(b"\x00garbage\x00")
    message = start_up_error(make_settings(model_dir=model))
    assert f"NAVPLAN_MODEL_DIR={model}" in message
    assert str(model / "weights.pt") in message and "corrupted" in message


def test_a_corrupt_database_names_the_setting(make_settings: Callable[..., Settings],
                                              tmp_path: Path) -> None:
    db = tmp_path / "not-a-db.sqlite3"
    db.write_bytes(b"this is not an SQLite database at all, just text" * 100)
    message = start_up_error(make_settings(db_path=db))
    assert f"NAVPLAN_DB_PATH={db}" in message and "\n" not in message
    assert db.read_bytes().startswith(b"this is not an SQLite")  # left as it was


def _serve(env_overrides: dict[str, str], tmp_path: Path) -> subprocess.CompletedProcess[str]:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = int(s.getsockname()[1])
    env = {k: v for k, v in os.environ.items() if not k.startswith("NAVPLAN_")}
    env.update({"NAVPLAN_PORT": str(port), "NAVPLAN_DB_PATH": str(tmp_path / "db.sqlite3"),
                **env_overrides})
    return subprocess.run([sys.executable, "-c", "from app.cli import main; main()", "serve"],
                          env=env, capture_output=True, text=True, timeout=120)


@pytest.mark.parametrize("case", ["model", "database"])
def test_serve_exits_3_with_one_line_and_no_traceback(case: str, tmp_path: Path) -> None:
    if case == "model":
        overrides = {"NAVPLAN_MODEL_DIR": str(tmp_path / "no-such-model")}
        needle = f"NAVPLAN_MODEL_DIR={tmp_path / 'no-such-model'}"
    else:
        (tmp_path / "db.sqlite3").write_text("not a database\n" * 200, encoding="utf-8")
        overrides = {}
        needle = f"NAVPLAN_DB_PATH={tmp_path / 'db.sqlite3'}"
    done = _serve(overrides, tmp_path)
    output = done.stdout + done.stderr
    assert done.returncode == 3, output
    assert "Traceback" not in output
    naming = [line for line in output.splitlines() if needle in line]
    assert len(naming) == 1, output


def test_serve_hands_uvicorn_the_parser_and_loop_the_settings_name() -> None:
    from app.cli.serve import _config

    config = _config(Settings(http="h11", loop="asyncio"), app=None)
    assert (config.http, config.loop) == ("h11", "asyncio")
    assert (_config(Settings(), app=None).http, _config(Settings(), app=None).loop) == (
        "auto", "auto")


def test_an_unknown_http_parser_is_one_clear_line(tmp_path: Path) -> None:
    done = _serve({"NAVPLAN_HTTP": "bogus"}, tmp_path)
    output = done.stdout + done.stderr
    assert "http: Input should be 'auto', 'httptools' or 'h11'" in output
    assert "Traceback" not in output


def test_a_missing_fine_model_names_its_setting(make_settings: Callable[..., Settings],
                                                tmp_path: Path) -> None:
    if not SMALL_MODEL.is_dir():
        pytest.skip(f"{SMALL_MODEL} is not in this checkout")
    message = start_up_error(make_settings(model_dir=SMALL_MODEL,
                                           fine_model_dir=tmp_path / "no-such-model"))
    assert f"NAVPLAN_FINE_MODEL_DIR={tmp_path / 'no-such-model'}" in message
    assert "\n" not in message


def test_fine_maps_go_to_the_fine_model_the_store_names(make_settings: Callable[..., Settings],
                                                       tmp_path: Path) -> None:
    """``<model_store>/default-fine`` names the model for fine maps; /models shows it, and a
    plan on a fine map comes from it."""
    from map_factory import fine_grained_doc
    from translator_fixture import save_tiny

    from app.maps.schema import NavMap
    from app.translator.api import Translator

    store = tmp_path / "store"
    store.mkdir()
    place = save_tiny(store, "edge-pointer-routes")
    fine = save_tiny(store, "edge-pointer", seed=1, cf_runs=False)
    (store / "default-fine").write_text(fine.name + "\n")
    with TestClient(create_app(make_settings(model_dir=place, model_store=store))) as c:
        wait_ready(c)
        card = c.get("/models").json()
        alone = Translator.load(fine)
        assert card["fine_model"] == f"{alone.name}@{alone.version}"
        doc = fine_grained_doc()
        r = c.post("/plan", json={"map": doc, "start": "O-1", "instruction": "go out"})
        assert r.status_code == 200, r.text
        want = alone.plan(NavMap.model_validate(doc), "O-1", "go out")
        assert r.json()["behaviors"] == want.behaviors and r.json()["path"] == want.path


@pytest.mark.parametrize("named_goals", [True, False])
def test_named_goals_follow_their_setting(make_settings: Callable[..., Settings],
                                          tmp_path: Path, named_goals: bool) -> None:
    """NAVPLAN_NAMED_GOALS reaches the loaded translator: on, a plan ends in the room the
    last sentence names (the tiny model's beam reaches office 3, tests/test_goals.py);
    off, the model's own plan answers."""
    from map_factory import place_level_doc
    from translator_fixture import save_tiny

    from app.maps.schema import NavMap
    from app.translator.api import Translator

    model = save_tiny(tmp_path, "edge-pointer")
    text = "exit to the left. office 3 is on your right"
    settings = make_settings(model_dir=model, model_store=tmp_path, named_goals=named_goals)
    with TestClient(create_app(settings)) as c:
        wait_ready(c)
        r = c.post("/plan", json={"map": place_level_doc(), "start": "O-1",
                                  "instruction": text})
        counted = c.get("/metrics").text
    assert r.status_code == 200, r.text
    want = Translator.load(model, named_goals=named_goals).plan(
        NavMap.model_validate(place_level_doc()), "O-1", text)
    assert (r.json()["goal"] == "O-3") is named_goals and r.json()["path"] == want.path
    assert any("office 3" in w or "O-3" in w for w in r.json()["warnings"]) is named_goals
    assert r.json()["held_by"] == (["named_goals"] if named_goals else [])
    assert ('navplan_plans_held_total{rule="named_goals"} 1.0' in counted) is named_goals


@pytest.mark.parametrize("landmark_goals", [True, False])
def test_landmark_goals_follow_their_setting(make_settings: Callable[..., Settings],
                                             tmp_path: Path, landmark_goals: bool) -> None:
    """NAVPLAN_LANDMARK_GOALS reaches the loaded translator: on, a plan whose last sentence
    mentions a landmark the folder's table knows for the map ends where the table favours
    (a place of the tiny model's beam), with a warning; off, the model's plan answers."""
    from map_factory import place_level_doc
    from translator_fixture import save_tiny

    from app.graph.behavioral import BehavioralGraph
    from app.maps.schema import NavMap
    from app.translator.api import Translator
    from app.translator.landmark_goals import BEAM, LandmarkGoals
    from app.translator.models.mapkeys import map_key
    from app.translator.store.folder import repack_model

    navmap = NavMap.model_validate(place_level_doc())
    graph = BehavioralGraph(navmap)
    text = "leave office 1. take the door just past the vase"
    plain = Translator.load(save_tiny(tmp_path, "edge-pointer"))
    greedy = plain.plan(navmap, "O-1", text)
    beam = plain.plan(navmap, "O-1", text, beam_size=BEAM)
    target = next(graph.place(c.goal) for c in (beam, *beam.alternatives)
                  if graph.place(c.goal) != graph.place(greedy.goal))
    goals = LandmarkGoals({map_key(graph): {"vase": {target: 40}}}, weight=20.0)
    model = repack_model(plain.stored.directory, tmp_path / "with", landmark_goals=goals)
    settings = make_settings(model_dir=model, model_store=tmp_path,
                             landmark_goals=landmark_goals)
    with TestClient(create_app(settings)) as c:
        wait_ready(c)
        r = c.post("/plan", json={"map": place_level_doc(), "start": "O-1",
                                  "instruction": text})
    assert r.status_code == 200, r.text
    assert (r.json()["goal"] == target) is landmark_goals
    assert r.json()["path"] == (Translator.load(model).plan(navmap, "O-1", text).path
                                if landmark_goals else greedy.path)
    assert any("instructions known on this map" in w
               for w in r.json()["warnings"]) is landmark_goals
    assert r.json()["held_by"] == (["landmark_goals"] if landmark_goals else [])
