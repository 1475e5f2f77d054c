"""JSON read-back: the depth scan is one linear pass and agrees with the parser."""

from __future__ import annotations

import json

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pursuit_common import schema as S

TRICKY = st.text(alphabet='ab"\\[]{}\u00e9\u2603:,', max_size=12)
JSON_VALUES = st.recursive(
    st.none() | st.booleans() | st.integers(-5, 5) | TRICKY,
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(TRICKY, inner, max_size=3),
    max_leaves=20)


def depth(v: object) -> int:
    if isinstance(v, list):
        return 1 + max((depth(x) for x in v), default=0)
    if isinstance(v, dict):
        return 1 + max((depth(x) for x in v.values()), default=0)
    return 0


@settings(max_examples=300, deadline=None)
@given(value=JSON_VALUES, ascii_only=st.booleans(), block=st.sampled_from([1, 2, 3, 7, 1 << 20]))
def test_depth_scan_matches_the_parsed_depth(value, ascii_only, block):
    """Brackets and escaped quotes inside strings never count, at any block boundary."""
    text = json.dumps(value, ensure_ascii=ascii_only)
    old, S._SCAN_BLOCK = S._SCAN_BLOCK, block
    try:
        assert S.json_depth(text) == depth(value)
    finally:
        S._SCAN_BLOCK = old


@pytest.mark.parametrize("closed", [True, False])
def test_400_kb_of_escaped_quotes_is_one_linear_pass(closed):
    text = '{"a": "' + '\\"' * 200_000 + ('"}' if closed else "")
    blocks: list[int] = []
    assert S.json_depth(text, blocks) == 1
    assert sum(blocks) == len(text)  # each byte looked at once, in one block per MiB
    if closed:
        assert S.loads(text, "config.json", dict)["a"] == '"' * 200_000
    else:
        with pytest.raises(ValueError, match="config.json is not valid JSON"):
            S.loads(text, "config.json", dict)


def test_too_deep_and_too_large_are_one_line_errors(monkeypatch):
    with pytest.raises(ValueError, match="nests 100000 levels deep"):
        S.loads("[" * 100_000 + "]" * 100_000, "summary.json")
    monkeypatch.setattr(S, "MAX_JSON_CHARS", 1000)
    with pytest.raises(ValueError, match="summary.json is too large"):
        S.loads('"' + "x" * 1000 + '"', "summary.json")


def test_set_value_with_escaped_quotes_is_parsed_at_once():
    from baselines.cli import _parse_sets

    v = json.dumps('"' * 100_000)
    assert _parse_sets([f"note={v}"]) == {"note": '"' * 100_000}
    with pytest.raises(ValueError, match="--set x: the value nests deeper than 64"):
        _parse_sets(["x=" + "[" * 65 + "]" * 65])
