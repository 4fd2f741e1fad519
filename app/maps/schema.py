"""Pydantic models of the map format and the fixed vocabularies it draws on.

A map is a set of typed nodes (places, or decision points grouped into places)
joined by directed edges, each labelled with one robot behavior and the
landmarks passed along it.

>>> m = NavMap.model_validate({"id": "tiny", "nodes": [
...     {"id": "O-1", "type": "office"}, {"id": "C-1", "type": "corridor"}],
...     "edges": [{"source": "O-1", "behavior": "oor", "target": "C-1"}]})
>>> m.edges[0].behavior, m.node_index()["C-1"].place_id
('oor', 'C-1')
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

__all__ = [
    "BEHAVIORS",
    "BEHAVIOR_RULES",
    "ID_PATTERN",
    "LANDMARK_TYPES",
    "MAX_EDGES",
    "MAX_NODES",
    "MAX_ROUTES",
    "NODE_TYPES",
    "OPEN_TYPES",
    "ROOM_TYPES",
    "Edge",
    "Landmark",
    "NavMap",
    "Node",
    "Route",
]

BehaviorName = Literal[
    "ool", "oor", "iol", "ior", "oio", "lt", "rt", "cf", "sp", "chl", "chr", "chs"
]
NodeType = Literal["room", "lab", "office", "kitchen", "hall", "corridor", "bathroom"]
LandmarkType = Literal[
    "bike", "bed", "bookshelf", "chair", "clock", "computer", "dustbin", "fridge", "lamp",
    "locker", "photo", "printer", "shelf", "shoes", "sink", "sofa", "table", "tv", "vase",
    "window",
]

BEHAVIORS: tuple[str, ...] = BehaviorName.__args__  # type: ignore[attr-defined]
NODE_TYPES: tuple[str, ...] = NodeType.__args__  # type: ignore[attr-defined]
LANDMARK_TYPES: tuple[str, ...] = LandmarkType.__args__  # type: ignore[attr-defined]

ROOM_TYPES = frozenset({"room", "lab", "office", "kitchen", "bathroom"})
OPEN_TYPES = frozenset({"corridor", "hall"})

# behavior -> (allowed source types, allowed target types); checked on all 100 dataset maps.
BEHAVIOR_RULES: dict[str, tuple[frozenset[str], frozenset[str]]] = {
    "ool": (ROOM_TYPES, OPEN_TYPES),
    "oor": (ROOM_TYPES, OPEN_TYPES),
    "iol": (OPEN_TYPES, ROOM_TYPES),
    "ior": (OPEN_TYPES, ROOM_TYPES),
    "oio": (ROOM_TYPES, ROOM_TYPES),
    "lt": (OPEN_TYPES, OPEN_TYPES),
    "rt": (OPEN_TYPES, OPEN_TYPES),
    "cf": (OPEN_TYPES, OPEN_TYPES),
    "sp": (OPEN_TYPES, OPEN_TYPES),
    "chl": (OPEN_TYPES, OPEN_TYPES),
    "chr": (OPEN_TYPES, OPEN_TYPES),
    "chs": (OPEN_TYPES, OPEN_TYPES),
}

MAX_NODES = 5_000
MAX_EDGES = 20_000
MAX_ROUTES = 10_000
MAX_ROUTE_CHARS = 4_000
MAX_INSTRUCTION_CHARS = 2_000  # a route's instruction, as long as a plan request's
ID_PATTERN = r"^[A-Za-z0-9_.:@#\-]{1,64}$"

Identifier = Annotated[str, Field(pattern=ID_PATTERN, description="1-64 of A-Z a-z 0-9 _.:@#-")]
# NaN and infinities (JSON's NaN, 1e999) are refused, not stored as null.
Coordinate = Annotated[float, Field(allow_inf_nan=False, description="drawing position")]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Landmark(_Strict):
    """Something the robot passes along an edge, on one side; ``x`` and ``y``, given
    together, say where it stands in the map's drawing. On a ``cf`` loop of a map drawn
    to scale they say where along the corridor it stands, and on which side
    (:mod:`app.refine.layout_marks`). This text is the schema's description in the
    service's OpenAPI document, so its examples are in ``tests/test_validate.py``.
    """

    type: LandmarkType
    side: Literal["left", "right"]
    count: Annotated[int, Field(ge=1, le=99)] | None = None
    x: Coordinate | None = None
    y: Coordinate | None = None

    @model_validator(mode="after")
    def _both_or_neither(self) -> Landmark:
        if (self.x is None) != (self.y is None):
            given = "x" if self.y is None else "y"
            raise ValueError(f"give the landmark's x and y together, or neither: it has "
                             f"only {given}")
        return self

    @property
    def xy(self) -> tuple[float, float] | None:
        return None if self.x is None or self.y is None else (self.x, self.y)

    def token(self) -> str:
        """The paper's attribute spelling: ``2lamp-r``."""
        prefix = "" if self.count in (None, 1) else str(self.count)
        return f"{prefix}{self.type}-{self.side[0]}"


class Node(_Strict):
    """A place, or a decision point inside the place named by ``place``."""

    id: Identifier
    type: NodeType
    name: Annotated[str, Field(min_length=1, max_length=64)] | None = None
    place: Identifier | None = None
    x: Coordinate | None = None
    y: Coordinate | None = None

    @property
    def place_id(self) -> str:
        return self.place if self.place is not None else self.id


class Edge(_Strict):
    """One behavior that takes the robot from ``source`` to ``target``."""

    source: Identifier
    behavior: BehaviorName
    target: Identifier
    landmarks: Annotated[list[Landmark], Field(max_length=32)] = Field(default_factory=list)

    def attr_token(self) -> str:
        """The behavior with its landmark attributes: ``cf[2lamp-r,vase-l]``."""
        if not self.landmarks:
            return self.behavior
        return f"{self.behavior}[{','.join(lm.token() for lm in self.landmarks)}]"


class Route(_Strict):
    """A route driven on the map, in the dataset's plan notation: the start, then a
    behavior and the place it reaches for every step (``O-3 ool C-2 cf C-2 iol R-1``).

    On a place-level map a corridor is one node, so the map cannot say how many
    ``cf`` steps lie between two of its doors; routes driven on it can, and the
    edge-pointer translator reads those counts when it plans on the map. ``instruction``,
    where known, holds the directions a person gave for the route: the landmark goals read
    where such words lead on the map (:mod:`app.translator.landmark_goals`).
    """

    plan: Annotated[str, Field(min_length=1, max_length=MAX_ROUTE_CHARS)]
    instruction: Annotated[str, Field(min_length=1, max_length=MAX_INSTRUCTION_CHARS)] | None = None

    def tokens(self) -> list[str]:
        return self.plan.split()


class NavMap(_Strict):
    """A whole map. Use :func:`app.maps.validate_map` to check it beyond its schema."""

    id: Identifier
    nodes: Annotated[list[Node], Field(min_length=1, max_length=MAX_NODES)]
    edges: Annotated[list[Edge], Field(max_length=MAX_EDGES)]
    routes: Annotated[list[Route], Field(max_length=MAX_ROUTES)] | None = None

    @field_validator("id")
    @classmethod
    def _named_in_a_url(cls, value: str) -> str:
        if not value.strip("."):  # "/maps/.." is "/maps/" to every client
            raise ValueError(f"a map id of dots alone ({value!r}) cannot be named in a URL")
        return value

    def node_index(self) -> dict[str, Node]:
        return {n.id: n for n in self.nodes}

    @property
    def declares_places(self) -> bool:
        """Whether nodes name the places they lie in: the mark of a fine-grained map."""
        return any(n.place is not None and n.place != n.id for n in self.nodes)

    @property
    def drawn_to_scale(self) -> bool:
        """A place-level map with ``x`` and ``y`` on every node."""
        return bool(self.nodes) and not self.declares_places and all(
            n.x is not None and n.y is not None for n in self.nodes)
