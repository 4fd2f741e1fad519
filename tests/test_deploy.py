"""deploy/: the compose file names only settings the service reads, with values it accepts;
Prometheus scrapes every replica; the guide explains what the compose file sets."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import pytest
import yaml

from app.service.settings import Settings

ROOT = Path(__file__).resolve().parents[1]
DEPLOY = ROOT / "deploy"
PREFIX = Settings.model_config["env_prefix"]
SETTING_NAMES = {f"{PREFIX}{name.upper()}": name for name in Settings.model_fields}


def variable(field: str) -> str:
    """The environment variable of a Settings field; a field that is gone fails here."""
    assert field in Settings.model_fields, f"Settings has no field {field!r}"
    return f"{PREFIX}{field.upper()}"


def _compose() -> dict[str, Any]:
    doc: dict[str, Any] = yaml.safe_load((DEPLOY / "compose.yaml").read_text(encoding="utf-8"))
    return doc


def _replicas() -> dict[str, dict[str, str]]:
    """Every service that runs navplan (it sets NAVPLAN_* variables): its environment."""
    found = {}
    for name, service in _compose()["services"].items():
        env = service.get("environment") or {}
        if any(key.startswith(PREFIX) for key in env):
            found[name] = {k: str(v) for k, v in env.items()}
    return found


def _substituted(value: str) -> str:
    """``${VAR:?message}`` and ``${VAR}`` as compose fills them, with a stand-in value."""
    return re.sub(r"\$\{(\w+)[^}]*\}", lambda m: f"{m[1].lower()}0", value)


def test_there_are_two_replicas_with_the_same_settings() -> None:
    replicas = _replicas()
    assert len(replicas) == 2, sorted(replicas)
    first, second = replicas.values()
    assert first == second


def test_every_variable_the_deploy_folder_names_is_a_setting() -> None:
    text = "\n".join(p.read_text(encoding="utf-8") for p in sorted(DEPLOY.iterdir()))
    named = set(re.findall(rf"\b{PREFIX}[A-Z0-9_]+\b", text))
    assert named, "the deploy folder names no setting"
    assert named <= set(SETTING_NAMES), f"not settings: {sorted(named - set(SETTING_NAMES))}"


@pytest.mark.parametrize("replica", sorted(_replicas()))
def test_each_replica_environment_is_valid_settings(replica: str) -> None:
    env = _replicas()[replica]
    values = {SETTING_NAMES[k]: _substituted(v) for k, v in env.items()}
    settings = Settings(**values)  # raises on a value the service would refuse
    assert settings.database_url is not None and settings.api_token is not None
    assert settings.host == "0.0.0.0"


def test_replicas_share_the_compose_postgres() -> None:
    compose = _compose()
    pg = compose["services"]["postgres"]["environment"]
    for name, env in _replicas().items():
        url = _substituted(env[variable("database_url")])
        assert url == (f"postgresql://{pg['POSTGRES_USER']}:postgres_password0@postgres:5432/"
                       f"{pg['POSTGRES_DB']}"), name
        assert "postgres" in compose["services"][name]["depends_on"]


def test_prometheus_scrapes_every_replica_on_its_port() -> None:
    compose = _compose()
    mounts = compose["services"]["prometheus"]["volumes"]
    assert "./prometheus.yml:/etc/prometheus/prometheus.yml:ro" in mounts
    config = yaml.safe_load((DEPLOY / "prometheus.yml").read_text(encoding="utf-8"))
    targets = {t for job in config["scrape_configs"] if job.get("metrics_path") == "/metrics"
               for group in job["static_configs"] for t in group["targets"]}
    assert targets == {f"{name}:{env[variable('port')]}" for name, env in _replicas().items()}


def test_the_guide_explains_every_setting_the_compose_file_sets() -> None:
    guide = (ROOT / "docs" / "deploy.md").read_text(encoding="utf-8")
    used = {k for env in _replicas().values() for k in env}
    missing = sorted(v for v in used if f"`{v}`" not in guide)
    assert not missing, f"docs/deploy.md does not explain {missing}"
