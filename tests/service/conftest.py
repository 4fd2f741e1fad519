"""Fixtures for the service tests: an app factory with a test double, clients, maps."""

from __future__ import annotations

import json
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest
from fastapi import FastAPI
from fastapi.testclient import TestClient

from app.service.main import create_app
from app.service.settings import Settings
from service.doubles import FirstValidPlannerDouble, double_factory
from service.helpers import FLOOR, wait_ready


@pytest.fixture
def bundled_dir(tmp_path: Path) -> Path:
    d = tmp_path / "bundled"
    d.mkdir()
    (d / "test-floor.json").write_text(json.dumps(FLOOR), encoding="utf-8")
    return d


@pytest.fixture
def make_settings(tmp_path: Path, bundled_dir: Path) -> Callable[..., Settings]:
    model_dir = tmp_path / "model"
    model_dir.mkdir(exist_ok=True)

    def make(**overrides: Any) -> Settings:
        values: dict[str, Any] = {"maps_dir": bundled_dir, "db_path": tmp_path / "db.sqlite3",
                                  "model_dir": model_dir, "model_store": tmp_path,
                                  "log_level": "info"}
        values.update(overrides)
        return Settings(**values)
    return make


@pytest.fixture
def double() -> FirstValidPlannerDouble:
    return FirstValidPlannerDouble()


@pytest.fixture
def make_app(make_settings: Callable[..., Settings], double: FirstValidPlannerDouble
             ) -> Callable[..., FastAPI]:
    def make(translator: Any = None, **overrides: Any) -> FastAPI:
        return create_app(make_settings(**overrides),
                          translator_factory=double_factory(translator or double))
    return make


@pytest.fixture
def client(make_app: Callable[..., FastAPI]) -> Iterator[TestClient]:
    with TestClient(make_app()) as c:
        wait_ready(c)
        yield c
