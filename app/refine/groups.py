"""Position groups: the attachments of one corridor that routes link to each other.

A corridor's doors and junctions are one group when runs (or ``oio``) link them all;
a corridor whose attachments fall apart into groups no route links gets one group per
part, named ``C-0#0``, ``C-0#1``, ... in the order of their first door (or junction).
Output positions run from 0 and grow east or north, whichever way the axis lies.

>>> g = Group("C-1", "C-1", ("door", "O-1", "C-1"), low=-2, high=1, axis=2)
>>> g.node(1, 0), g.node(-2, 0), g.node(-2, 1), g.length
('C-1@0:W', 'C-1@3:W', 'C-1@3:E', 4)
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from app.refine.routes import Attachment
from app.refine.solve import Geometry

__all__ = ["COMPASS", "POSITION", "Group", "attachments", "groups"]

COMPASS = "ENWS"
# the ids Group.node gives: C-1@3:E
POSITION = re.compile(r"^(?P<group>[^@]+)@(?P<pos>\d+):(?P<heading>[ENWS])$")


@dataclass(frozen=True)
class Group:
    """One straight run of positions ``low..high`` (solver positions) of ``corridor``."""

    corridor: str
    name: str
    root: Attachment
    low: int
    high: int
    axis: int  # compass direction in which solver positions grow

    @property
    def length(self) -> int:
        return self.high - self.low + 1

    @property
    def reversed(self) -> bool:
        """Whether output positions count against solver positions (axis west or south)."""
        return self.axis >= 2

    def index(self, position: int) -> int:
        """The output position: from 0, growing east or north."""
        return self.high - position if self.reversed else position - self.low

    def heading(self, sign: int) -> int:
        """Compass direction of a robot heading along (0) or against (1) the axis."""
        return (self.axis + 2 * sign) % 4

    def node(self, position: int, sign: int) -> str:
        return f"{self.name}@{self.index(position)}:{COMPASS[self.heading(sign)]}"

    def positions(self) -> range:
        return range(self.low, self.high + 1)


def attachments(g: Geometry) -> dict[str, list[Attachment]]:
    """Every attachment of each corridor, in the order the routes reach them."""
    out: dict[str, list[Attachment]] = {}
    for run in g.facts.runs:
        for att in (run.entry, run.exit):
            members = out.setdefault(run.corridor, [])
            if att not in members:
                members.append(att)
    for att in g.doors.values():
        members = out.setdefault(att[2], [])
        if att not in members:
            members.append(att)
    return out


def _label(att: Attachment) -> str:
    """What a group is ordered by: its rooms, then its junctions, then the rest."""
    kind, a, b = att
    return {"door": f"0{a}", "junction": f"1{b}"}.get(kind, f"2{a}")


def groups(g: Geometry) -> dict[Attachment, Group]:
    """The group of each attachment (keyed by attachment)."""
    out: dict[Attachment, Group] = {}
    for corridor, members in sorted(attachments(g).items()):
        parts: dict[Attachment, list[Attachment]] = g.places.components(members)
        ordered = sorted(parts.values(), key=lambda atts: min(_label(a) for a in atts))
        for k, atts in enumerate(ordered):
            name = corridor if len(ordered) == 1 else f"{corridor}#{k}"
            where = [g.position(a) for a in atts]
            group = Group(corridor, name, g.group(atts[0]), min(where), max(where),
                          g.axis[corridor])
            for a in atts:
                out[a] = group
    return out
