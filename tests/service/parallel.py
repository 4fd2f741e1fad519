"""Run one function on several threads at once and fail on the first error any raised."""

from __future__ import annotations

import threading
from collections.abc import Callable


def in_threads(work: Callable[[int], None], n: int = 8, *, timeout_s: float = 60) -> None:
    """``work(0)`` ... ``work(n - 1)``, each on its own thread, started together."""
    errors: list[BaseException] = []
    barrier = threading.Barrier(n)

    def run(k: int) -> None:
        try:
            barrier.wait(timeout_s)
            work(k)
        except BaseException as err:  # reported below
            errors.append(err)

    threads = [threading.Thread(target=run, args=(k,)) for k in range(n)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout_s)
    assert not any(t.is_alive() for t in threads), f"still running after {timeout_s}s"
    assert not errors, errors
