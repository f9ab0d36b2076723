"""Prompt files: P_sys filled from the config, few-shot examples from real generated training
slots (in sync with their generator), a compact P_data, and a static part that is a prefix
of every full prompt and ends where the slot's data begins."""

import dataclasses
import json
import re

import pytest

from edgesched.core.config import Config, from_dict
from edgesched.macro.facts import NEED_CAP, failed_mask, slot_facts
from edgesched.macro.llm.prompt import (
    CHATML,
    ChatRenderer,
    PromptError,
    PromptSet,
    StaticPrefix,
    data_fields,
    format_examples,
    history_row,
    parse_examples,
    prompt_dir,
)
from edgesched.macro.llm.synthetic import synthetic_input

CFG = Config()
ROW = re.compile(r"^(f\d( [vg]\+\d(p-?\d+)?)+|s\d( [vg]-\d)+|h( (0|[+-]\d+))+)$")


def test_system_prompt_carries_the_configured_grid_power_and_action_forms():
    ps = PromptSet.load(CFG)
    assert f"{CFG.channel.n_rb} resource blocks" in ps.system and str(CFG.channel.p_max_dbm)[:2] in ps.system
    assert '["s1v>f1g",3]' in ps.system and "$" not in ps.system
    other = from_dict({"channel": {"p_max_dbm": 20.0}, "llm": {"max_actions": 3}})
    s = PromptSet.load(other).system
    assert '["f1g",20]' in s and "at most 3 actions" in s


def test_examples_come_from_a_training_trace_and_use_the_rows_of_their_data():
    text = (prompt_dir(CFG) / "examples.md").read_text()
    head = text.splitlines()[0]
    assert f"seed {CFG.llm.example_seed}," in head and CFG.llm.example_seed < CFG.eval.seed_base
    exs = parse_examples(text)
    assert len(exs) == CFG.llm.n_examples
    for ex in exs:
        rows = ex.data.split("\n")
        assert all(ROW.match(r) for r in rows), rows
        labels = {r.split()[0] for r in rows}
        ans = json.loads(ex.answer)
        assert list(ans) == ["a", "r"] and len(ans["a"]) <= CFG.llm.max_actions
        for key, _ in ans["a"]:
            for part in key.split(">"):
                assert part[:-1] in labels and part[-1] in "vg"


@pytest.mark.slow
def test_examples_file_is_what_the_generator_writes(tmp_path):
    """prompts/examples.md must be regenerated (`edgesched llm-examples`) when the pipeline,
    the facts or the data template change."""
    from edgesched.eval.examples import build_examples, header

    exs, meta = build_examples(CFG, workdir=tmp_path)
    assert (prompt_dir(CFG) / "examples.md").read_text() == format_examples(exs, header(meta))


def test_parse_examples_rejects_malformed_files():
    with pytest.raises(PromptError):
        parse_examples("## Example 1\n### data\nx\n")
    with pytest.raises(PromptError):
        parse_examples("## Example 1\n### data\nx\n### answer\n{not json\n")


def test_data_prompt_is_rows_of_ids_and_numbers():
    inp = synthetic_input(5, CFG, n_vehicles=12)
    facts = slot_facts(inp, CFG)
    assert facts.failed and facts.n_failed == int(failed_mask(inp).sum())
    data = PromptSet.load(CFG).data_text(facts, CFG.channel.p_max_dbm, [3, 0, -1])
    rows = data.split("\n")
    assert all(ROW.match(r) for r in rows), rows
    assert [r.split()[0] for r in rows] == ([f"f{j}" for j in range(1, len(facts.failed) + 1)]
                                            + [f"s{i}" for i in range(1, len(facts.surplus) + 1)] + ["h"])
    assert rows[-1] == "h +3 0 -1"
    for r, f in zip(rows, facts.failed):
        assert r.count("+") == len(f.links) and all(1 <= l.need <= NEED_CAP for l in f.links)
    assert [f.late_s for f in facts.failed] == sorted((f.late_s for f in facts.failed), reverse=True)
    assert history_row([]) == "" and "h" not in data_fields(facts, 23.0)["rows"].split("\n")[-1][:1]


def test_listing_is_capped_by_max_listed_whatever_the_vehicle_count():
    cfg = dataclasses.replace(CFG, llm=dataclasses.replace(CFG.llm, max_listed=1))
    inp = synthetic_input(5, cfg, n_vehicles=300)
    f = slot_facts(inp, cfg)
    assert len(f.failed) == 1 and f.n_failed > 1 and len(f.surplus) <= 1
    assert len(PromptSet.load(cfg).data_text(f, 23.0, [1, 2, 3]).split("\n")) <= 3


@pytest.mark.parametrize("template", [None, CHATML])
def test_static_part_is_a_text_prefix_of_the_full_prompt_up_to_the_data(template):
    ps = PromptSet.load(CFG)
    sp = StaticPrefix.build(ps, ChatRenderer(template))
    data = ps.data_text(slot_facts(synthetic_input(1, CFG), CFG), 23.0)
    static, suffix = sp.split(data)
    assert static == sp.text and sp.full_text(data) == static + suffix
    assert static.endswith("<|im_start|>user\n")            # the opening of the slot's turn is cached too
    assert suffix == data + "<|im_end|>\n<|im_start|>assistant\n"
    assert sp.text.count("<|im_start|>assistant") == len(ps.examples)


def test_a_template_that_breaks_the_prefix_is_refused():
    bad = "{% for m in messages %}{{ m['content'] }}{% endfor %}{% if add_generation_prompt %}!{% endif %}"
    tricky = ("{% for m in messages %}{% if loop.last %}LAST{% endif %}{{ m['content'] }}{% endfor %}")
    ps = PromptSet.load(CFG)
    StaticPrefix.build(ps, ChatRenderer(bad)).split("x")      # fine: appends only
    with pytest.raises(PromptError):
        StaticPrefix.build(ps, ChatRenderer(tricky)).split("x")
