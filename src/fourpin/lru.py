"""The one least-recently-used cache of the project: lazily built values, at most ``size``.

``functools.lru_cache`` caches a function's calls by their arguments; the caches here are
per object (a scorer's regions, a pool's scorers, a node's plans, a camera's rectifiers),
their keys are not the build's arguments (rounded settings, digests of polygons) and
their size comes from configuration, so they share this small class instead.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from collections.abc import Callable, Hashable
from typing import Generic, TypeVar

K = TypeVar("K", bound=Hashable)
V = TypeVar("V")


class LruCache(Generic[K, V]):
    """A thread-safe mapping of at most ``size`` keys to lazily built values; the least
    recently used entry goes first, handed to ``on_evict`` (e.g. to remove a body)."""

    def __init__(self, size: int, on_evict: Callable[[V], None] | None = None) -> None:
        """Keep at most ``size`` entries (0: none, every ``get`` builds); call
        ``on_evict(value)`` for each one dropped."""
        if int(size) < 0:
            raise ValueError(f"an LRU cache needs size >= 0, got {size}")
        self.size = int(size)
        self._on_evict = on_evict
        self._items: OrderedDict[K, V] = OrderedDict()
        self._lock = threading.Lock()

    def get(self, key: K, build: Callable[[], V]) -> V:
        """The value of ``key``, now the most recently used; on a miss ``build()`` makes it
        (outside the lock, so a slow build holds up no other thread), then it is kept."""
        with self._lock:
            if key in self._items:
                self._items.move_to_end(key)
                return self._items[key]
        value = build()
        with self._lock:
            self._items[key] = value
            self._items.move_to_end(key)
            evicted = [self._items.popitem(last=False)[1]
                       for _ in range(len(self._items) - self.size)]
        if self._on_evict is not None:
            for old in evicted:
                self._on_evict(old)
        return value

    def values(self) -> list[V]:
        """The cached values, least recently used first."""
        with self._lock:
            return list(self._items.values())

    def clear(self) -> None:
        """Drop every entry (``on_evict`` is not called)."""
        with self._lock:
            self._items.clear()

    def __contains__(self, key: object) -> bool:
        """Whether ``key`` is cached (its recency is left as it is)."""
        with self._lock:
            return key in self._items

    def __len__(self) -> int:
        """The number of cached entries."""
        with self._lock:
            return len(self._items)

    def __getstate__(self) -> dict[str, object]:
        """Pickled and deep-copied without the lock (a new one is made on loading)."""
        with self._lock:
            state = dict(self.__dict__, _items=OrderedDict(self._items))
        del state["_lock"]
        return state

    def __setstate__(self, state: dict[str, object]) -> None:
        """Restore a pickled cache with a fresh lock."""
        self.__dict__.update(state)
        self._lock = threading.Lock()
