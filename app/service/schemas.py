"""Request and response bodies of the HTTP API, split by role.

>>> PlanRequest.model_validate({"map_id": "m", "start": "O-1", "instruction": "go"}).beam_size
1
>>> try:
...     PlanRequest.model_validate({"map_id": "m", "start": "O-1", "instruction": "  "})
... except ValueError as err:
...     print(err.errors()[0]["loc"], err.errors()[0]["msg"])
('instruction',) Value error, instruction is empty or only whitespace
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import (
    AfterValidator,
    BaseModel,
    ConfigDict,
    Field,
    WithJsonSchema,
    field_validator,
    model_validator,
)
from pydantic.json_schema import SkipJsonSchema

from app.maps.schema import ID_PATTERN, MAX_ROUTES, NavMap, Route

__all__ = [
    "MAX_BATCH",
    "MAX_INSTRUCTION_CHARS",
    "Alternative",
    "Attention",
    "BatchItem",
    "BatchRequest",
    "BatchResponse",
    "ErrorProblem",
    "ErrorResponse",
    "FineModelCard",
    "Health",
    "MapSummary",
    "ModelCard",
    "PlanRequest",
    "PlanResponse",
    "Readiness",
    "RoutesRequest",
]

MAX_INSTRUCTION_CHARS = 2000
MAX_BATCH = 64
MAX_BEAM = 10

_MAP_ID_SCHEMA = {"type": "string", "pattern": ID_PATTERN,
                  "description": "1-64 of A-Z a-z 0-9 _.:@#-", "examples": ["office-floor"]}
# Nullable, not a union with None: a number gets one "valid string" error, not one per member.
# The published schema stays a plain string (null is how "not given" reads inside).
OptionalMapId = Annotated[str | None, Field(pattern=ID_PATTERN), WithJsonSchema(_MAP_ID_SCHEMA)]


def _not_blank(text: str) -> str:
    if not text.strip():
        raise ValueError("instruction is empty or only whitespace")
    return text


Instruction = Annotated[
    str, Field(min_length=1, max_length=MAX_INSTRUCTION_CHARS,
               description="free-form navigation instruction; over 150 words it is truncated",
               examples=["exit the office, turn right and enter the kitchen on your left"]),
    AfterValidator(_not_blank)]


class _In(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True)  # no coercion: false is not 0.0


class _Out(BaseModel):
    model_config = ConfigDict(extra="forbid")


class PlanRequest(_In):
    """Plan on a stored map (``map_id``) or on an inline ``map``: exactly one of the two."""

    model_config = ConfigDict(extra="forbid", strict=True, json_schema_extra={
        "oneOf": [{"required": ["map_id"]}, {"required": ["map"]}]})

    map_id: OptionalMapId = None
    map: NavMap | SkipJsonSchema[None] = Field(
        None, description="an inline map in the navplan format")
    start: Annotated[str, Field(pattern=ID_PATTERN, description="start node id",
                                examples=["O-3"])]
    instruction: Instruction
    beam_size: int = Field(1, ge=1, le=MAX_BEAM, description="above 1: n-best alternatives")
    attention: bool = Field(True, description="include the decoder's attention weights")

    @field_validator("map", mode="before")
    @classmethod
    def _strict_map(cls, value: Any) -> Any:
        """Nested models keep their own (lax) config: check the inline map strictly here."""
        if value is None or isinstance(value, NavMap):
            return value
        # A ValidationError raised here joins the request's errors, located under body.map.
        return NavMap.model_validate(value, strict=True)

    @model_validator(mode="after")
    def _one_map(self) -> PlanRequest:
        given = {"map_id", "map"} & self.model_fields_set
        if len(given) != 1:
            raise ValueError("give exactly one of map_id or map")
        if self.map_id is None and self.map is None:
            raise ValueError(f"{given.pop()} must not be null")
        return self


class BatchRequest(_In):
    requests: list[PlanRequest] = Field(min_length=1, max_length=MAX_BATCH)


class Attention(_Out):
    triplets: list[str] = Field(description="the triplets the model saw, in its input order")
    weights: list[list[float]] = Field(description="one row per decoding step over triplets, "
                                       "rounded to 5 decimal places")
    choices: list[list[float]] | None = Field(None, description=(
        "edge-pointer models: per step, the probability that the step takes each triplet "
        "(a cf run's on the edge that ends it; the rest of a row is stop's), rounded to 5 "
        "decimal places; null otherwise"))


class Alternative(_Out):
    behaviors: list[str]
    path: list[str]
    goal: str
    score: float


class PlanResponse(_Out):
    behaviors: list[str]
    path: list[str] = Field(description="start first, then one node per behavior")
    goal: str
    places: list[str] = Field(description="the path as places: on a fine-grained map each "
                              "position's corridor, on a place-level map the path itself")
    goal_place: str = Field(description="the place the plan ends in")
    score: float = Field(description="log-probability of the plan under the model")
    attention: Attention | None = Field(None, description="left out when attention is false")
    alternatives: list[Alternative] = Field(default_factory=list,
                                            description="n-best plans when beam_size > 1")
    model: str = Field(description="name@version of the model that made the plan: on a "
                       "fine-grained map, or a place-level map planned on its layout twin, "
                       "the model for fine maps where one is loaded")
    map_id: str
    warnings: list[str] = Field(default_factory=list,
                                description="e.g. a truncated instruction or map")
    held_by: list[str] = Field(default_factory=list, description=(
        "the rules that chose this plan over the model's likeliest, in order: named_goals "
        "(the rooms the instruction names), landmark_goals (where its landmark words led)"))
    decode_steps: int = 0


class ErrorProblem(_Out):
    location: str = Field(description="where, e.g. body.instruction or map.edges[3].target")
    message: str
    severity: Literal["error", "warning"] = "error"


class ErrorResponse(_Out):
    error: str = Field(description="a stable code, e.g. map_not_found")
    detail: str = Field(description="a sentence for people")
    problems: list[ErrorProblem] = Field(default_factory=list)


class BatchItem(_Out):
    status: int = Field(description="the HTTP status this item would have had alone")
    result: PlanResponse | None = None
    error: ErrorResponse | None = None


class BatchResponse(_Out):
    results: list[BatchItem]


class RoutesRequest(_In):
    routes: list[Route] = Field(min_length=1, max_length=MAX_ROUTES, description=(
        "routes driven on the map, in the plan notation: O-3 oor C-0 cf C-0 iol K-0"))


class MapSummary(_Out):
    id: str
    nodes: int
    edges: int = Field(description="also the number of triplets the map encodes to")
    node_types: dict[str, int]
    behaviors: dict[str, int]
    routes: int = Field(0, description="driven routes whose cf counts the translator reads")
    described_routes: int = Field(0, description="of them, routes that carry the instruction "
                                  "given for them, whose landmark words the translator reads")
    landmarks: int = Field(0, description="landmarks marked on edges: the translator prefers "
                           "the rooms by one an instruction finds its door by")
    granularity: str
    read_only: bool = Field(description="bundled with the service")
    etag: str
    updated_at: str | None = None
    warnings: list[str] = Field(default_factory=list)


class Health(_Out):
    status: Literal["ok"] = "ok"


class Readiness(_Out):
    status: Literal["ready", "loading", "failed"]
    model: bool
    maps: bool
    detail: str | None = None


class FineModelCard(_Out):
    """The model that plans fine-grained maps (and place-level maps drawn to scale)."""

    name: str
    version: str
    directory: str
    engine: str = Field(description="what runs the decoding stages: onnx or torch")
    config: dict[str, Any]
    metrics: dict[str, Any]
    card: str


class ModelCard(_Out):
    name: str
    version: str
    directory: str
    inference: str = Field(description="threads or batch")
    engine: str = Field(description="what runs the decoding stages: onnx or torch")
    config: dict[str, Any]
    metrics: dict[str, Any]
    card: str
    load_seconds: float
    warmup_seconds: float
    fine_model: str | None = Field(None, description="name@version of the model that plans "
                                   "fine-grained maps, when one is loaded beside this one")
    fine: FineModelCard | None = Field(None, description="that model's folder, config, "
                                       "metrics and card, when one is loaded")
