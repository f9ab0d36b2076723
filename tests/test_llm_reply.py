"""The LLM's reply language (no model): the per-slot menu holds only valid actions, the
language admits exactly the menu's replies, an action already proposed cannot be written
again, cut replies keep their complete actions, and every reply becomes canonical actions
the checker accepts."""

import dataclasses

import fastjsonschema
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from edgesched.core.config import Config
from edgesched.macro.actions import actions_schema
from edgesched.macro.checker import check, check_allocation
from edgesched.macro.facts import slot_facts
from edgesched.macro.llm import jump as J
from edgesched.macro.llm.reply import (
    HEAD,
    RATIONALE_KEY,
    Constraint,
    build_menu,
    completed_items,
    document,
    dump,
    parse,
    rest,
    to_actions,
    to_gbnf,
)
from edgesched.macro.llm.synthetic import synthetic_input

CFG = Config()
VALIDATE = fastjsonschema.compile(actions_schema())


def slot(seed=3, n=12):
    inp = synthetic_input(seed, CFG, n_vehicles=n)
    facts = slot_facts(inp, CFG)
    return inp, facts, build_menu(facts, CFG)


def accepts(e, text):
    for ch in text:
        e = J.deriv(e, ch)
        if e is J.FAIL:
            return False
    return J.nullable(e)


def test_menu_offers_only_transfers_a_source_can_give_and_low_powers():
    inp, facts, menu = slot()
    assert menu.transfers and menu.keys
    give = {(f"s{i}", "vg"[l.link]): l.give for i, s in enumerate(facts.surplus, 1) for l in s.links}
    for key, vals in menu.transfers.items():
        src, dst = key.split(">")
        assert vals == tuple(range(1, 10)) and menu.gives[key] == give[(src[:-1], src[-1])] >= 1
        j = int(dst[1:-1])
        assert "vg".index(dst[-1]) in [l.link for l in facts.failed[j - 1].links]
    for key, levels in menu.powers.items():
        f = facts.failed[int(key[1:-1]) - 1]
        p = {l.link: l.power_dbm for l in f.links}["vg".index(key[-1])]
        assert levels and all(p + 0.5 <= v <= CFG.channel.p_max_dbm for v in levels)


def test_the_language_admits_menu_replies_and_nothing_else():
    _, _, menu = slot()
    e = document(menu)
    k = next(iter(menu.transfers))
    top = menu.transfers[k][-1]
    assert accepts(e, dump([(k, top)], "ok"))
    assert accepts(e, dump([], ""))
    assert not accepts(e, dump([(k, 10)], "ok"))                      # one digit
    assert not accepts(e, dump([(k, 0)], "ok"))
    assert not accepts(e, dump([("s9v>f9v", 1)], "ok"))               # not in the menu
    assert not accepts(e, dump([(k, 1)] * (menu.max_actions + 1), ""))  # too many
    assert not accepts(e, dump([], "x" * (menu.rationale_chars + 1)))
    assert not accepts(e, '{"a":[],"r":"NO CAPS"}')


def test_an_action_already_proposed_cannot_be_written_again():
    _, _, menu = slot()
    k1, k2 = list(menu.transfers)[:2]
    first = HEAD + f'["{k1}",1]'
    r = rest(menu, first)
    assert r is not None
    assert not accepts(r, f',["{k1}",1]' + RATIONALE_KEY + '"}')      # same key, any value
    assert not accepts(r, f',["{k1}",2]' + RATIONALE_KEY + '"}')
    assert accepts(r, f',["{k2}",1]' + RATIONALE_KEY + '"}')
    assert accepts(r, RATIONALE_KEY + 'done"}')
    # the engine's view: a new grammar exactly when another action is complete
    c = Constraint(menu)
    gbnf, cur = c.start()
    assert gbnf.startswith("root ::= ") and cur.forced() == HEAD
    assert c.after(HEAD + f'["{k1}"') is None
    new = c.after(first)
    assert new is not None and new[0] != gbnf and not new[1].done
    assert c.after(first + ",") is None                              # nothing new completed


def test_max_actions_and_the_rationale_length_force_the_closing_text():
    _, _, menu = slot()
    keys = list(menu.keys)[:menu.max_actions]
    text = HEAD + ",".join(f'["{k}",{menu.values(k)[0]}]' for k in keys)
    cur = J.Cursor(rest(menu, text))
    assert cur.forced() == RATIONALE_KEY
    cur.feed_text(RATIONALE_KEY + "a" * menu.rationale_chars)
    assert cur.forced() == '"}'


@settings(max_examples=60, deadline=None)
@given(st.data())
def test_every_prefix_of_a_reply_keeps_exactly_its_complete_actions(data):
    inp, facts, menu = slot(seed=data.draw(st.integers(0, 30)))
    if not menu.keys:
        return
    keys = data.draw(st.lists(st.sampled_from(menu.keys), unique=True, max_size=menu.max_actions))
    items = [(k, data.draw(st.sampled_from(menu.values(k)))) for k in keys]
    why = data.draw(st.text(alphabet="abc f1+", max_size=menu.rationale_chars))
    text = dump(items, why)
    full = parse(text, menu)
    assert full.complete and full.error is None and full.rationale == why
    assert full.actions == to_actions(items, menu)[0]
    VALIDATE(full.actions)
    for i in range(len(text)):
        cut = parse(text[:i], menu)
        assert cut.error is None and not cut.complete
        assert len(cut.actions) == len(completed_items(text[:i])[0]) <= len(items)
        assert cut.actions == full.actions[:len(cut.actions)]
    res = check(full.actions, inp, CFG)
    assert check_allocation(res.alloc, inp, CFG) == []


def test_a_reply_that_is_not_valid_is_an_error_and_keeps_the_actions_before_it():
    _, _, menu = slot()
    k = next(iter(menu.transfers))
    r = parse(HEAD + f'["{k}",1],["zz', menu)
    assert r.error is not None and len(r.actions) == 1
    r = parse(HEAD + f'["{k}",1],["{k}",1]],"r":""}}', menu)
    assert r.error == "an action is repeated"


def test_rows_map_to_the_slot_vehicles_and_links_and_a_count_is_clipped_to_the_give():
    inp, facts, menu = slot()
    k = next(iter(menu.transfers))
    (big,), _ = to_actions([(k, 9)], menu)
    assert big["n_cells"] == min(9, menu.gives[k])
    (a,), bad = to_actions([(k, 1)], menu)
    assert not bad
    src, dst = k.split(">")
    assert a["src_vehicle"] == facts.surplus[int(src[1:-1]) - 1].vehicle
    assert a["dst_vehicle"] == facts.failed[int(dst[1:-1]) - 1].vehicle
    assert a["src_link"] == {"v": "v2i", "g": "g2a"}[src[-1]] and a["n_cells"] == 1
    assert to_actions([("s7v>f1v", 1)], menu)[1] == ["s7v>f1v"]


@pytest.mark.parametrize("n", [1, 2, 3])
def test_the_grammar_text_is_printed_from_the_same_expression(n):
    cfg = dataclasses.replace(CFG, llm=dataclasses.replace(CFG.llm, max_actions=n))
    facts = slot_facts(synthetic_input(3, cfg, n_vehicles=12), cfg)
    g = to_gbnf(document(build_menu(facts, cfg)))
    assert g.count("root ::=") == 1 and g.startswith('root ::= "{\\"a\\":["')
    assert "[ +\\-.0123456789>abcdefghijklmnopqrstuvwxyz]){0,16}" in g
