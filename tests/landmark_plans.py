"""What the landmark tests share: the bundled office-floor's fine twin, which marks its
landmarks, and plans written by hand to weigh against them."""

from __future__ import annotations

from pathlib import Path

from app.maps import load_map
from app.translator.plans import PlanResult

MAPS = Path(__file__).resolve().parent.parent / "maps"
FINE = load_map(MAPS / "office-floor-fine.json")


def plan(behaviors: list[str], path: list[str], score: float = -1.0,
         *alternatives: PlanResult) -> PlanResult:
    """A plan of ``behaviors`` over the node ``path``, ending at its last node."""
    return PlanResult(behaviors=behaviors, path=path, goal=path[-1], score=score, triplets=[],
                      attention=[], alternatives=list(alternatives))
