"""Incremental reply parser: on every prefix of a valid reply it returns exactly the action
objects already closed; complete replies parse like json.loads; garbage is an error."""

import json

import jsonschema
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from edgesched.core.config import Config
from edgesched.macro.actions import dump_reply, grammar_from_schema, parse_partial, reply_schema
from edgesched.macro.llm.stage import interpret_reply

ws = st.sampled_from(["", " ", "\n", "  \n\t"])
transfer = st.fixed_dictionaries({
    "type": st.just("transfer_rb"), "src_vehicle": st.integers(0, 300), "src_link": st.sampled_from(["v2i", "g2a"]),
    "dst_vehicle": st.integers(-5, 300), "dst_link": st.sampled_from(["v2i", "g2a"]), "n_rb": st.integers(-3, 60)})
power = st.fixed_dictionaries({
    "type": st.just("update_power"), "vehicle": st.integers(0, 300), "link": st.sampled_from(["v2i", "g2a"]),
    "power_dbm": st.one_of(st.integers(-5, 30), st.floats(-5, 30, allow_nan=False).map(lambda x: round(x, 3)))})
rationale = st.text(alphabet=st.characters(codec="utf-8", exclude_categories=["Cs"]), max_size=30)


@st.composite
def reply_text(draw):
    """A valid reply and, for each action, the offset just after its closing brace."""
    actions = draw(st.lists(st.one_of(transfer, power), max_size=4))
    parts, ends = ["{", draw(ws), '"actions"', draw(ws), ":", draw(ws), "["], []
    for k, a in enumerate(actions):
        parts.append(draw(ws))
        parts.append(json.dumps(a, separators=draw(st.sampled_from([(",", ":"), (", ", ": ")]))))
        ends.append(len("".join(parts)))
        parts.append(draw(ws))
        if k < len(actions) - 1:
            parts.append(",")
    parts += ["]", draw(ws), ",", draw(ws), '"rationale"', ":", draw(ws),
              json.dumps(draw(rationale), ensure_ascii=draw(st.booleans())), draw(ws), "}", draw(ws)]
    return "".join(parts), actions, ends


@settings(max_examples=60, deadline=None)
@given(reply_text())
def test_every_prefix_yields_exactly_the_closed_actions(case):
    text, actions, ends = case
    for i in range(len(text) + 1):
        r = parse_partial(text[:i])
        assert r.error is None, (text[:i], r.error)
        assert r.actions == [a for a, e in zip(actions, ends) if e <= i], text[:i]
    full = parse_partial(text)
    assert full.complete and full.actions == json.loads(text)["actions"]
    assert full.rationale == json.loads(text)["rationale"]


@pytest.mark.parametrize("text", [
    "[1,2]", "hello", '{"actions":[1,2}', '{"actions" 3}', '{actions:[]}', '{"actions":[],"rationale":"x"} junk',
    '{"actions":[{"type":"transfer_rb",}]}', '{"actions":[tru]}', '{"actions":[1.2.3]}',
])
def test_garbage_is_an_error(text):
    assert parse_partial(text).error is not None
    actions, rat, err = interpret_reply(text, "eog")
    assert actions == [] and err is not None


def test_actions_not_a_list_and_early_stop_are_invalid():
    assert parse_partial('{"actions":5,"rationale":"x"}').error == "'actions' is not a list"
    # the model stopped (end of generation) inside the document: not valid JSON
    _, _, err = interpret_reply('{"actions":[{"type":"update_power","vehicle":1,"link":"v2i","power_dbm":20}]', "eog")
    assert err is not None
    # the budget cut it: the complete action is kept
    acts, rat, err = interpret_reply('{"actions":[{"type":"update_power","vehicle":1,"link":"v2i","power_dbm":20},{"ty',
                                     "token_budget")
    assert err is None and len(acts) == 1 and rat == ""


def test_partial_number_and_literal_at_the_end_are_incomplete():
    assert parse_partial('{"actions":[{"n_rb":1').actions == []
    assert parse_partial('{"actions":[1').actions == []
    assert parse_partial('{"actions":[1,').actions == [1]
    assert parse_partial('{"actions":[tr').error is None
    assert parse_partial('{"actions":[NaN,').actions[0] != parse_partial('{"actions":[NaN,').actions[0]  # NaN kept


def test_schema_and_grammar():
    cfg = Config()
    s = reply_schema(cfg)
    assert list(s["properties"]) == ["actions", "rationale"]        # actions before the rationale
    assert s["properties"]["actions"]["maxItems"] == cfg.llm.max_actions
    assert s["properties"]["rationale"]["maxLength"] == cfg.llm.rationale_max_chars
    good = json.loads(dump_reply([{"type": "transfer_rb", "src_vehicle": 1, "src_link": "v2i", "dst_vehicle": 2,
                                   "dst_link": "g2a", "n_rb": 2}], "ok"))
    jsonschema.validate(good, s)
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate({"actions": [{"type": "transfer_rb", "src_vehicle": 1}], "rationale": ""}, s)
    narrow = reply_schema(cfg, src_ids=[5, 3], dst_ids=[7])
    tr, pw = narrow["properties"]["actions"]["items"]["oneOf"]
    assert tr["properties"]["src_vehicle"] == {"enum": [3, 5]} and pw["properties"]["vehicle"] == {"enum": [7]}
    assert list(tr["properties"])[0] == "type"
    only_power = reply_schema(cfg, src_ids=[], dst_ids=[7])["properties"]["actions"]["items"]
    assert only_power["properties"]["type"] == {"const": "update_power"}
    g = grammar_from_schema(narrow)
    assert "root ::=" in g and '\\"transfer_rb\\"' in g
