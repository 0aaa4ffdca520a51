"""The explicit memo: bounded, least recently used out, owned by whoever creates it."""

import pytest

from gaitforge.memo import Memo, built


def test_least_recently_used_goes_first():
    memo = Memo(maxsize=2)
    built(memo, "a", lambda: 1)
    built(memo, "b", lambda: 2)
    built(memo, "a", lambda: 99)  # touch a: b is now the oldest
    built(memo, "c", lambda: 3)
    assert "a" in memo and "c" in memo and "b" not in memo
    assert len(memo) == 2 and memo.builds == 3 and memo.hits == 1
    assert built(memo, "b", lambda: 20) == 20  # rebuilt, not remembered


def test_no_memo_always_builds():
    calls = []
    for _ in range(3):
        built(None, "k", lambda: calls.append(1))
    assert len(calls) == 3


def test_two_memos_share_nothing():
    m1, m2 = Memo(), Memo()
    assert built(m1, "k", lambda: "one") == "one"
    assert built(m2, "k", lambda: "two") == "two"


def test_a_memo_keeps_something():
    with pytest.raises(ValueError):
        Memo(maxsize=0)
