"""Difference constraints ``value(b) - value(a) = d`` over integers or integers mod n, each
with the route that asked for it, so that a contradiction can name every route behind it.

A union-find keeps each component's values relative to its root; the constraints that
merged components form a forest, and the path through it between two variables is the
chain of reasons that fixes their difference.

>>> p = Potentials(modulus=0)
>>> p.add("A", "B", 2, Reason(0, "A to B is 2"))
>>> p.add("B", "C", 3, Reason(1, "B to C is 3"))
>>> p.difference("A", "C")
5
>>> try:
...     p.add("A", "C", 4, Reason(2, "A to C is 4"))
... except Contradiction as err:
...     [r.route for r in err.reasons]
[0, 1, 2]
"""

from __future__ import annotations

from collections import deque
from collections.abc import Hashable, Iterable
from dataclasses import dataclass
from typing import Generic, TypeVar

__all__ = ["Contradiction", "Potentials", "Reason"]

K = TypeVar("K", bound=Hashable)


@dataclass(frozen=True)
class Reason:
    """What one route says: ``route`` is its index in the map's ``routes``."""

    route: int
    text: str


class Contradiction(Exception):
    """A constraint that disagrees with those already held; ``reasons`` are all of them,
    the new one last. Internal to refining: :mod:`app.refine.errors` turns it into a
    map error."""

    def __init__(self, reasons: list[Reason]):
        self.reasons = reasons
        super().__init__("; ".join(f"routes[{r.route}]: {r.text}" for r in reasons))


class Potentials(Generic[K]):
    """Values known relative to each other; ``modulus`` 0 for plain integers."""

    def __init__(self, modulus: int = 0):
        self.modulus = modulus
        self._parent: dict[K, K] = {}
        self._offset: dict[K, int] = {}  # value(x) - value(parent(x))
        self._links: dict[K, list[tuple[K, int, Reason]]] = {}

    def _norm(self, value: int) -> int:
        return value % self.modulus if self.modulus else value

    def __contains__(self, key: object) -> bool:
        return key in self._parent

    def touch(self, key: K) -> None:
        """Make ``key`` a variable of its own if it is not one yet."""
        if key not in self._parent:
            self._parent[key] = key
            self._offset[key] = 0
            self._links[key] = []

    def find(self, key: K) -> tuple[K, int]:
        """The root of ``key``'s component and ``value(key) - value(root)``."""
        self.touch(key)
        path = []
        node = key
        while self._parent[node] != node:
            path.append(node)
            node = self._parent[node]
        total = 0
        for item in reversed(path):  # compress: point each one at the root directly
            total = self._norm(total + self._offset[item])
            self._offset[item] = total
            self._parent[item] = node
        return node, self._offset[key] if path else 0

    def add(self, a: K, b: K, diff: int, reason: Reason) -> None:
        """Require ``value(b) - value(a) = diff``; raise :class:`Contradiction` if it can't."""
        root_a, off_a = self.find(a)
        root_b, off_b = self.find(b)
        if root_a == root_b:
            if self._norm(off_b - off_a) != self._norm(diff):
                raise Contradiction([*self.explain(a, b), reason])
            return
        self._parent[root_b] = root_a
        self._offset[root_b] = self._norm(off_a + diff - off_b)
        self._links[a].append((b, diff, reason))
        self._links[b].append((a, -diff, reason))

    def same(self, a: K, b: K) -> bool:
        return self.find(a)[0] == self.find(b)[0]

    def difference(self, a: K, b: K) -> int | None:
        """``value(b) - value(a)``, or None when nothing relates them."""
        root_a, off_a = self.find(a)
        root_b, off_b = self.find(b)
        return self._norm(off_b - off_a) if root_a == root_b else None

    def explain(self, a: K, b: K) -> list[Reason]:
        """The reasons that relate ``a`` to ``b``, in order along the chain."""
        came: dict[K, tuple[K, Reason] | None] = {a: None}
        todo = deque([a])
        while todo and b not in came:
            node = todo.popleft()
            for other, _, reason in self._links.get(node, ()):
                if other not in came:
                    came[other] = (node, reason)
                    todo.append(other)
        chain: list[Reason] = []
        node = b
        while came.get(node) is not None:
            prev, reason = came[node]  # type: ignore[misc]
            chain.append(reason)
            node = prev
        return chain[::-1]

    def components(self, keys: Iterable[K]) -> dict[K, list[K]]:
        """``keys`` grouped by component root, each group in the order given."""
        out: dict[K, list[K]] = {}
        for key in keys:
            out.setdefault(self.find(key)[0], []).append(key)
        return out
