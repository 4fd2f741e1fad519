"""Dependencies of the routes, as ``Annotated`` aliases taken as plain parameters.

They are ``async`` although none awaits: FastAPI runs plain ``def`` dependencies
on its thread pool, a thread hop per dependency per request.
"""

from __future__ import annotations

import hmac
from typing import Annotated

from fastapi import Depends, HTTPException, Request
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer

from app.service.catalog import MapCatalog
from app.service.inference import Planner
from app.service.metrics import ServiceMetrics
from app.service.settings import Settings
from app.service.state import ServiceState

__all__ = [
    "CatalogDep",
    "MetricsDep",
    "PlannerDep",
    "SettingsDep",
    "StateDep",
    "WriterDep",
    "tokens_match",
]

_bearer = HTTPBearer(auto_error=False, description="NAVPLAN_API_TOKEN, when it is set")


async def get_state(request: Request) -> ServiceState:
    state: ServiceState = request.app.state.navplan
    return state


StateDep = Annotated[ServiceState, Depends(get_state)]


async def get_settings(state: StateDep) -> Settings:
    return state.settings


async def get_catalog(state: StateDep) -> MapCatalog:
    return state.require_catalog()


async def get_planner(state: StateDep) -> Planner:
    return state.require_planner()


async def get_metrics(state: StateDep) -> ServiceMetrics:
    return state.metrics


SettingsDep = Annotated[Settings, Depends(get_settings)]
CatalogDep = Annotated[MapCatalog, Depends(get_catalog)]
PlannerDep = Annotated[Planner, Depends(get_planner)]
MetricsDep = Annotated[ServiceMetrics, Depends(get_metrics)]


def tokens_match(given: str, expected: str) -> bool:
    """Constant-time comparison, so the answer's timing leaks nothing of the token.

    >>> tokens_match("s3cret", "s3cret"), tokens_match("s3cre", "s3cret")
    (True, False)
    """
    return hmac.compare_digest(given.encode(), expected.encode())


async def require_writer(settings: SettingsDep,
                   credentials: Annotated[HTTPAuthorizationCredentials | None,
                                          Depends(_bearer)]) -> None:
    """Writes need ``Authorization: Bearer <NAVPLAN_API_TOKEN>`` when the token is set."""
    if settings.api_token is None:
        return
    challenge = {"WWW-Authenticate": "Bearer"}
    if credentials is None or credentials.scheme.lower() != "bearer":
        raise HTTPException(401, "this write needs Authorization: Bearer <token>",
                            headers=challenge)
    if not tokens_match(credentials.credentials, settings.api_token.get_secret_value()):
        raise HTTPException(401, "the bearer token is not valid", headers=challenge)


WriterDep = Annotated[None, Depends(require_writer)]
