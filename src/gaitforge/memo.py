"""An explicit, bounded store of built objects (CasADi functions, transcriptions), owned by its caller.

Building a CasADi function or an NLP costs milliseconds to seconds; evaluating one costs
microseconds. A computation that builds the same object many times (a sweep, a bisection over
pushes, a re-simulation) therefore creates one :class:`Memo` and passes it to the builders it
calls; a builder given ``memo=None`` builds afresh. Nothing is kept at module level: two
computations never share a store unless their caller hands them the same one, and a store lives
exactly as long as its owner.

>>> memo = Memo(maxsize=2)
>>> built(memo, "a", lambda: [1])
[1]
>>> built(memo, "a", lambda: [2])    # the stored object, not a new one
[1]
>>> memo.hits, memo.builds
(1, 1)
>>> built(None, "a", lambda: [2])    # no store: always built
[2]
"""

from __future__ import annotations

from collections.abc import Callable, Hashable
from typing import TypeVar

from cachetools import LRUCache

T = TypeVar("T")


class Memo:
    """A bounded least-recently-used map of key -> built object, with hit and build counts.

    Parameters
    ----------
    maxsize : int
        Objects kept; the least recently used goes first when a new one would exceed it.
    store : object, optional
        What the builders this Memo is handed may keep beyond the process, carried for them
        (the general walking path's :class:`~gaitforge.walking.general_gait.TranscriptionStore`);
        None: nothing is kept on disk.
    """

    def __init__(self, maxsize: int = 64, store: object | None = None):
        if int(maxsize) < 1:
            raise ValueError("a Memo keeps at least one object")
        self.store = store
        self._objects: LRUCache = LRUCache(maxsize=int(maxsize))
        self.hits = 0
        self.builds = 0

    @property
    def maxsize(self) -> int:
        return int(self._objects.maxsize)

    def __len__(self) -> int:
        return len(self._objects)

    def __contains__(self, key: Hashable) -> bool:
        return key in self._objects

    def get(self, key: Hashable, build: Callable[[], T]) -> T:
        """The object stored under ``key``, built by ``build()`` (and stored) when absent."""
        try:
            value = self._objects[key]
        except KeyError:
            value = build()
            self._objects[key] = value
            self.builds += 1
            return value
        self.hits += 1
        return value

    def values(self) -> list:
        """The stored objects, least recently used first."""
        return list(self._objects.values())


def built(memo: Memo | None, key: Hashable, build: Callable[[], T]) -> T:
    """``memo.get(key, build)``, or ``build()`` when there is no memo."""
    return build() if memo is None else memo.get(key, build)
