"""fourpin.lru.LruCache: the one LRU cache (size, recency, eviction, threads, pickling)."""

from __future__ import annotations

import copy
import pickle
import threading

import pytest

from fourpin.lru import LruCache


def test_keeps_the_most_recently_used_and_builds_only_on_a_miss() -> None:
    built: list[str] = []
    evicted: list[str] = []
    cache: LruCache[str, str] = LruCache(2, on_evict=evicted.append)

    def get(key: str) -> str:
        return cache.get(key, lambda: built.append(key) or key.upper())

    assert [get(k) for k in "aba"] == ["A", "B", "A"] and built == ["a", "b"]
    assert get("c") == "C" and evicted == ["B"]            # "a" was used after "b"
    assert "a" in cache and "b" not in cache and len(cache) == 2
    assert cache.values() == ["A", "C"]                    # least recently used first
    get("b")
    assert evicted == ["B", "A"] and built == ["a", "b", "c", "b"]
    cache.clear()
    assert len(cache) == 0 and evicted == ["B", "A"]


def test_cached_none_is_a_hit_and_size_zero_keeps_nothing() -> None:
    calls = []
    cache: LruCache[int, None] = LruCache(1)
    for _ in range(3):
        assert cache.get(0, lambda: calls.append(1)) is None
    assert len(calls) == 1
    none: LruCache[int, int] = LruCache(0)
    assert none.get(1, lambda: 5) == 5 and len(none) == 0
    with pytest.raises(ValueError, match="size >= 0"):
        LruCache(-1)


def test_threads_share_it_and_it_pickles_without_its_lock() -> None:
    cache: LruCache[int, int] = LruCache(8)
    threads = [threading.Thread(target=lambda i=i: [cache.get(k % 10, lambda k=k: k % 10)
                                                  for k in range(i, i + 200)])
               for i in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(cache) == 8 and all(cache.get(v, lambda: -1) == v for v in cache.values())
    for other in (pickle.loads(pickle.dumps(cache)), copy.deepcopy(cache)):
        assert other.values() == cache.values() and other.size == 8
        other.get(99, lambda: 99)
        assert 99 not in cache
