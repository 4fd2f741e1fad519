"""Service settings: one pydantic-settings class, read from ``NAVPLAN_*`` variables.

Nothing else in the service reads the environment.

>>> s = Settings(port=9000, api_token="secret")
>>> s.port, s.api_token.get_secret_value() if s.api_token else None
(9000, 'secret')
>>> Settings(api_token="  ").api_token is None
True
>>> try:
...     Settings(host="0.0.0.0")
... except ValueError as err:
...     print("NAVPLAN_API_TOKEN" in str(err), "NAVPLAN_ALLOW_OPEN_WRITES=1" in str(err))
True True
>>> Settings(host="0.0.0.0", allow_open_writes=True).host
'0.0.0.0'
"""

from __future__ import annotations

import ipaddress
from pathlib import Path
from typing import Literal

from pydantic import Field, SecretStr, field_validator, model_validator
from pydantic_settings import BaseSettings, SettingsConfigDict

__all__ = ["ROOT", "Settings", "is_loopback"]

ROOT = Path(__file__).resolve().parents[2]  # the repository (or image) root


def is_loopback(host: str) -> bool:
    """Whether binding ``host`` keeps the service on this machine.

    >>> [is_loopback(h) for h in ("127.0.0.1", "::1", "localhost", "0.0.0.0", "10.1.2.3", "")]
    [True, True, True, False, False, False]
    """
    if host.strip().lower() == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip().strip("[]")).is_loopback
    except ValueError:  # a host name: it may resolve to anything
        return False


class Settings(BaseSettings):
    """Every knob of the service; each field is ``NAVPLAN_<FIELD>`` in the environment."""

    model_config = SettingsConfigDict(env_prefix="NAVPLAN_", frozen=True, extra="forbid")

    host: str = Field(default="127.0.0.1", description="address to bind")
    port: int = Field(default=8000, ge=1, le=65535, description="port to bind")
    model_dir: Path | None = Field(
        default=None, description="translator folder; unset: the one <model_store>/default names")
    fine_model_dir: Path | None = Field(
        default=None, description="model for fine-grained maps; unset: the one "
        "<model_store>/default-fine names, if that file exists (else the default plans all)")
    layout_twins: bool = Field(
        default=True, description="with a model for fine-grained maps: plan a place-level map "
        "drawn to scale (x and y on every node) on the fine map its layout gives")
    named_goals: bool = Field(
        default=True, description="hold a plan to the rooms the instruction names (office 5, "
        "Room-8): its goal in the last sentence, its stops on the way in order, when a beam "
        "of 4 or 16 holds such a plan")
    landmark_goals: bool = Field(
        default=True, description="a plan whose last sentence names no room but a landmark may "
        "end where that word's instructions ended on the same map (the model folder's "
        "training instructions, the map's routes that carry theirs) or by the landmarks the "
        "map marks on its edges, when a beam of 4 holds such a plan")
    model_store: Path = Field(default=ROOT / "model_store", description="model folders")
    maps_dir: Path = Field(default=ROOT / "maps", description="bundled read-only maps, *.json")
    db_path: Path = Field(default=ROOT / "var" / "navplan.sqlite3",
                          description="SQLite file of uploaded maps (created if missing)")
    database_url: SecretStr | None = Field(
        default=None, description="postgresql://user:password@host:5432/db: keep uploaded maps "
        "in PostgreSQL, shared by every replica; unset: the SQLite file NAVPLAN_DB_PATH")
    db_pool_size: int = Field(default=8, ge=1, le=100,
                              description="most PostgreSQL connections per worker process")
    workers: int = Field(default=1, ge=1, le=64,
                         description="server processes, each with its own model")
    api_token: SecretStr | None = Field(
        default=None, description="bearer token for POST/PUT/DELETE /maps; unset: writes open")
    allow_open_writes: bool = Field(
        default=False, description="serve writes without a token on a non-loopback address; "
        "unset, the service refuses to start that way")
    max_body_bytes: int = Field(default=2 * 1024 * 1024, ge=1024,
                                description="larger request bodies get 413")
    worker_threads: int = Field(default=2, ge=1, le=64, description="inference threads")
    torch_threads: int = Field(default=1, ge=1, le=64,
                               description="torch intra-op threads (parallelism is the workers)")
    inference: Literal["threads", "batch"] = Field(
        default="batch", description="a thread pool of single plans, or micro-batches")
    max_batch_size: int = Field(default=32, ge=1, le=256,
                                description="largest micro-batch handed to plan_batch")
    engine: Literal["onnx", "torch"] = Field(
        default="onnx", description="what runs an edge pointer's decoding: onnx (exported "
        "from the torch model at start-up, run by ONNX Runtime) or torch (eager)")
    map_cache_size: int = Field(default=256, ge=1, description="parsed maps kept in memory")
    shutdown_timeout_s: float = Field(default=30.0, gt=0,
                                      description="on SIGTERM, longest wait for requests")
    http: Literal["auto", "httptools", "h11"] = Field(
        default="auto", description="uvicorn's HTTP parser: auto takes httptools when "
        "installed, else h11")
    loop: Literal["auto", "uvloop", "asyncio"] = Field(
        default="auto", description="uvicorn's event loop: auto takes uvloop when installed")
    log_level: Literal["debug", "info", "warning", "error"] = Field(
        default="info", description="log level of the JSON logs")

    @field_validator("api_token", "database_url")
    @classmethod
    def _blank_is_unset(cls, token: SecretStr | None) -> SecretStr | None:
        """``NAVPLAN_API_TOKEN=`` (empty) means no token, not an empty one; so for the URL."""
        return token if token is not None and token.get_secret_value().strip() else None

    @field_validator("database_url")
    @classmethod
    def _postgres_only(cls, url: SecretStr | None) -> SecretStr | None:
        """Only PostgreSQL URLs; the message shows the scheme, never the password."""
        scheme = url.get_secret_value().split("://", 1)[0] if url is not None else "postgresql"
        if scheme not in ("postgresql", "postgres"):
            raise ValueError(f"NAVPLAN_DATABASE_URL must start with postgresql://, not "
                             f"{scheme[:20]!r}")
        return url

    @model_validator(mode="after")
    def _no_open_writes_on_the_network(self) -> Settings:
        """Off loopback, writes need NAVPLAN_API_TOKEN unless NAVPLAN_ALLOW_OPEN_WRITES=1."""
        if self.api_token is None and not self.allow_open_writes and not is_loopback(self.host):
            raise ValueError(
                f"NAVPLAN_HOST={self.host} is not a loopback address and NAVPLAN_API_TOKEN is "
                "unset, so anyone who reaches it could change the maps: set NAVPLAN_API_TOKEN, "
                "or NAVPLAN_ALLOW_OPEN_WRITES=1 to serve open writes on purpose")
        return self
