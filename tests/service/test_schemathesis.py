"""Property-based checks of /plan and /maps against the service's own OpenAPI schema.

Schemathesis reads the schema the app publishes and generates requests from
it: no answer may be a 5xx, and every answer must match the status codes and
bodies that the schema documents, and requests that break the schema must be
refused. Only "every schema-valid request gets a 2xx" is left out: a map can
fit the JSON schema and still break the map rules (a dangling edge, a start
node that is not in it), and those are 422 by design. A request that breaks the
schema by its size (an array past its maxItems of long strings) may also be
refused with 413 by the body limit. Examples are bounded per operation so the
run stays short. The app is the real one (lifespan, SQLite store in a
temporary folder) with the translator test double.
"""

from __future__ import annotations

import json
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import schemathesis
from hypothesis import HealthCheck, settings
from schemathesis.checks import positive_data_acceptance
from schemathesis.config import SchemathesisConfig
from schemathesis.python import asgi

from app.service.main import create_app
from app.service.settings import Settings
from service.doubles import FirstValidPlannerDouble, double_factory
from service.helpers import FLOOR

MAX_EXAMPLES = 20
TOKEN = "schemathesis-token"

ROOT = Path(tempfile.mkdtemp(prefix="navplan-schemathesis-"))
(ROOT / "bundled").mkdir()
(ROOT / "bundled" / "test-floor.json").write_text(json.dumps(FLOOR), encoding="utf-8")
(ROOT / "model").mkdir()
APP = create_app(Settings(maps_dir=ROOT / "bundled", db_path=ROOT / "db.sqlite3",
                          model_dir=ROOT / "model", model_store=ROOT, log_level="warning",
                          api_token=TOKEN),
                 translator_factory=double_factory(FirstValidPlannerDouble()))
REJECTIONS = ["400", "401", "403", "404", "405", "406", "409", "413", "415", "422", "428", "429"]
CONFIG = SchemathesisConfig.from_dict(
    {"checks": {"negative_data_rejection": {"expected-statuses": REJECTIONS}}})
schema = schemathesis.openapi.from_asgi("/openapi.json", APP, config=CONFIG).include(
    path_regex=r"^/(plan|maps)")


@pytest.fixture(scope="module", autouse=True)
def _clean_up() -> Iterator[None]:
    yield
    asgi.shutdown_lifespans()
    shutil.rmtree(ROOT, ignore_errors=True)


@schema.parametrize()
@settings(max_examples=MAX_EXAMPLES, deadline=None, suppress_health_check=list(HealthCheck))
def test_plan_and_maps_follow_their_schema(case: Any) -> None:
    response = case.call_and_validate(headers={"Authorization": f"Bearer {TOKEN}"},
                                      excluded_checks=[positive_data_acceptance])
    assert response.status_code < 500, response.text
