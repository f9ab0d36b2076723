"""Jump-forward matcher (no model): the text it forces is exactly what every valid reply
continues with, it follows every valid reply to its end, and it refuses text outside the
reply language."""

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from edgesched.core.config import Config
from edgesched.macro.facts import slot_facts
from edgesched.macro.llm import jump as J
from edgesched.macro.llm.reply import HEAD, RATIONALE_KEY, build_menu, document, dump
from edgesched.macro.llm.synthetic import synthetic_input

CFG = Config()
MENU = build_menu(slot_facts(synthetic_input(3, CFG, n_vehicles=12), CFG), CFG)


def walk(text):
    """(forced texts met along ``text``, cursor at its end): at each position the forced
    text must be what ``text`` continues with."""
    cur = J.Cursor(document(MENU))
    i, forced = 0, []
    while i < len(text):
        f = cur.forced()
        if f:
            assert text.startswith(f, i), (text[:i], f)
            forced.append(f)
            cur.feed_text(f)
            i += len(f)
        else:
            cur.feed(text[i].encode("utf-8"))
            i += 1
    return forced, cur


def test_punctuation_and_key_tails_are_forced():
    cur = J.Cursor(document(MENU))
    assert cur.forced() == HEAD
    cur.feed_text(HEAD + "[")
    assert cur.forced() == '"'
    only = [k for k in MENU.transfers if k.startswith("s1v>")]
    cur.feed_text('"s1v>')
    assert cur.forced() == "f"                       # every transfer goes to a failed row
    if len({k[5:] for k in only}) == 1:
        assert cur.forced().startswith(only[0][4:])
    k = next(iter(MENU.transfers))
    cur = J.Cursor(document(MENU))
    cur.feed_text(HEAD + f'["{k}"')
    assert cur.forced() == ","
    cur.feed_text(",9" if 9 in MENU.transfers[k] else f",{MENU.transfers[k][-1]}")
    assert cur.forced() == "]"                       # single-digit counts: the item closes


def test_text_outside_the_language_desyncs():
    for bad in ['{"b', HEAD + '["zz', HEAD + '],"r":"A', HEAD + '],"r":""}}']:
        cur = J.Cursor(document(MENU))
        with pytest.raises(J.Desync):
            cur.feed_text(bad)


def test_multibyte_characters_may_span_tokens():
    cur = J.Cursor(J.seq(J.lit('"'), J.rep(J.Cls('"', neg=True), 0, 4), J.lit('"')))
    cur.feed_text('"')
    b = "é".encode("utf-8")
    cur.feed(b[:1])
    assert cur.pending and cur.forced() == "" and not cur.done
    cur.feed(b[1:] + b'"')
    assert cur.done


def test_next_after_looks_ahead_without_moving():
    cur = J.Cursor(document(MENU))
    chars, open_, end = cur.next_after(HEAD)
    assert "[" in chars and "]" in chars and not open_ and not end
    assert cur.forced() == HEAD                      # unchanged
    chars, open_, _ = cur.next_after(HEAD + RATIONALE_KEY)
    assert open_ is False and "a" in chars and '"' in chars


@settings(max_examples=80, deadline=None)
@given(st.data())
def test_every_valid_reply_is_followed_and_forced_text_is_its_continuation(data):
    keys = data.draw(st.lists(st.sampled_from(MENU.keys), unique=True, max_size=MENU.max_actions))
    items = [(k, data.draw(st.sampled_from(MENU.values(k)))) for k in keys]
    why = data.draw(st.text(alphabet="abcz 019+-.>", max_size=MENU.rationale_chars))
    text = dump(items, why)
    forced, cur = walk(text)
    assert cur.done
    free = len(text) - sum(map(len, forced))
    # only choices are free: ≤ 8 characters per action (kind, rows, links, value, the list's ',' or ']') + the rationale
    assert free <= 8 * len(items) + len(why) + 2
