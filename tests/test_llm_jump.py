"""Jump-forward matcher (no model): the text it forces is exactly what every valid reply
continues with, it follows every valid compact reply to its end, and it refuses text
outside the reply language."""

import json

import jsonschema
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from edgesched.core.config import Config
from edgesched.macro.actions import POWER_FIELDS, TRANSFER_FIELDS, grammar_from_schema, reply_schema
from edgesched.macro.llm.jump import Automaton, Desync, Unsupported, forced_text

CFG = Config()
NARROW = reply_schema(CFG, src_ids=[3, 5, 12], dst_ids=[7])


def walk(schema, text):
    """(forced texts met along ``text``, cursor at its end): at each position the forced
    text must be what ``text`` continues with."""
    cur = Automaton(schema).cursor()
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


def test_keys_punctuation_and_enum_tails_are_forced():
    cur = Automaton(NARROW).cursor()
    assert cur.forced() == '{"actions":['
    cur.feed_text('{"actions":[{')
    assert cur.forced() == '"type":"'
    cur.feed_text('"type":"t')
    assert cur.forced() == 'ransfer_rb","src_vehicle":'        # the const once "t" picked it
    cur.feed_text('ransfer_rb","src_vehicle":1')
    assert cur.forced() == '2,"src_link":"'                     # only 12 starts with 1
    cur.feed_text('2,"src_link":"v')
    assert cur.forced() == '2i","dst_vehicle":7,"dst_link":"'  # a single destination is forced too
    cur.feed_text('2i","dst_vehicle":7,"dst_link":"g2a","n_rb":')
    assert cur.forced() == ""                                   # a free integer
    cur.feed_text("1")
    assert cur.forced() == ""                                   # more digits or the end of the object
    cur.feed_text('}]')
    assert cur.forced() == ',"rationale":"' and not cur.done
    cur.feed_text(',"rationale":"ok')
    assert cur.forced() == ""
    cur.feed_text('"')
    assert cur.forced() == "}"
    cur.feed_text("}")
    assert cur.done and cur.forced() == ""


def test_number_rules_follow_the_grammar():
    cur = Automaton(NARROW).cursor()
    cur.feed_text('{"actions":[{"type":"transfer_rb","src_vehicle":3,"src_link":"v2i","dst_vehicle":7,'
                  '"dst_link":"v2i","n_rb":0')
    assert cur.forced() == "}"                                  # a leading 0 has no more digits
    cur = Automaton(NARROW).cursor()
    cur.feed_text('{"actions":[{"type":"update_power","vehicle":7,"link":"v2i","power_dbm":1' + "0" * 15)
    assert cur.forced() == ""                                   # '.', an exponent or '}'
    cur.feed_text(".5")
    assert cur.forced() == ""
    with pytest.raises(Desync):
        cur.feed_text("-")


def test_max_items_and_max_length_force_the_closing_characters():
    s = reply_schema(CFG, src_ids=[], dst_ids=[7])                  # power updates only
    one = '{"type":"update_power","vehicle":7,"link":"v2i","power_dbm":23}'
    cur = Automaton(s).cursor()
    cur.feed_text('{"actions":[' + ",".join([one] * CFG.llm.max_actions))
    assert cur.forced() == '],"rationale":"'
    cur.feed_text('],"rationale":"' + "x" * CFG.llm.rationale_max_chars)
    assert cur.forced() == '"}'


def test_text_outside_the_language_desyncs():
    for bad in ['{"actions":[{"type":"x', '{ "actions"', '{"actions":[{"type":"update_power","vehicle":8',
                '{"actions":[],"rationale":"a"}}']:
        cur = Automaton(NARROW).cursor()
        with pytest.raises(Desync):
            cur.feed_text(bad)


def test_multibyte_characters_may_span_tokens():
    cur = Automaton(NARROW).cursor()
    cur.feed_text('{"actions":[],"rationale":"')
    b = "é".encode("utf-8")
    cur.feed(b[:1])
    assert cur.pending and cur.forced() == "" and not cur.done
    cur.feed(b[1:] + b'"}')
    assert cur.done


def test_unsupported_schema_is_refused():
    with pytest.raises(Unsupported):
        Automaton({"type": "object", "properties": {"a": {"type": "integer"}}, "required": []})
    with pytest.raises(Unsupported):
        Automaton({"type": "string", "pattern": "^a+$"})


def test_the_grammar_is_compact():
    g = grammar_from_schema(NARROW)
    assert 'space ::= ""' in g.split("\n") and '" "?' not in g


ids = st.sampled_from([3, 5, 12])
links = st.sampled_from(["v2i", "g2a"])
transfer = st.fixed_dictionaries({"type": st.just("transfer_rb"), "src_vehicle": ids, "src_link": links,
                                  "dst_vehicle": st.just(7), "dst_link": links, "n_rb": st.integers(-99, 10**6)}
                              ).map(lambda d: {k: d[k] for k in TRANSFER_FIELDS})
power = st.fixed_dictionaries({"type": st.just("update_power"), "vehicle": st.just(7), "link": links,
                               "power_dbm": st.one_of(st.integers(-30, 30),
                                                      st.floats(-30, 30, allow_nan=False).map(lambda x: round(x, 3)))}
                           ).map(lambda d: {k: d[k] for k in POWER_FIELDS})
rationale = st.text(alphabet=st.characters(codec="utf-8", exclude_categories=["Cs"]),
                    max_size=CFG.llm.rationale_max_chars)


@settings(max_examples=80, deadline=None)
@given(st.lists(st.one_of(transfer, power), max_size=CFG.llm.max_actions), rationale, st.booleans())
def test_every_valid_compact_reply_is_followed_and_forced_text_is_its_continuation(actions, why, ascii_only):
    doc = {"actions": actions, "rationale": why}
    jsonschema.validate(doc, NARROW)
    text = json.dumps(doc, separators=(",", ":"), ensure_ascii=ascii_only)
    forced, cur = walk(NARROW, text)
    assert cur.done
    free = len(text) - sum(map(len, forced))
    # only values are free: ≤ 20 characters per action (first letters, digits, closing) + the rationale
    assert free <= 20 * len(actions) + len(json.dumps(why, ensure_ascii=ascii_only)) + 2


def test_forced_text_of_a_bare_start():
    a = Automaton(reply_schema(CFG))
    assert forced_text(a.start) == '{"actions":['
