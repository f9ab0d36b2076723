"""Prompt files: P_sys filled from the config, few-shot examples from real generated training
slots (in sync with their generator), a compact P_data of numbered menu entries, and a static
part that is a prefix of every full prompt and ends where the slot's data begins."""

import dataclasses
import json
import re

import pytest

from edgesched.core.config import Config, from_dict
from edgesched.macro.facts import failed_mask, slot_facts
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
from edgesched.macro.llm.reply import REASONS, build_menu, clauses
from edgesched.macro.llm.synthetic import synthetic_input

CFG = Config()
ROW = re.compile(r"^([1-9] f[1-9][vg]([1-9] s[1-9][vg][1-9]| p-?\d+)|h( (0|[+-]\d+))+)$")


def data_of(facts, cfg=CFG, history=()):
    return PromptSet.load(cfg).data_text(build_menu(facts, cfg), history)


def test_system_prompt_carries_the_configured_grid_power_and_action_forms():
    ps = PromptSet.load(CFG)
    assert f"{CFG.channel.n_rb} resource blocks" in ps.system and str(CFG.channel.p_max_dbm)[:2] in ps.system
    assert "1 f1g2 s2g9" in ps.system and "$" not in ps.system
    assert all(r in ps.system for r in REASONS)
    other = from_dict({"channel": {"p_max_dbm": 20.0}, "llm": {"max_actions": 3}})
    s = PromptSet.load(other).system
    assert "to 20 dBm" in s and "numbers of 3 rows" in s


def test_examples_come_from_a_training_trace_and_use_the_rows_of_their_data():
    text = (prompt_dir(CFG) / "examples.md").read_text()
    head = text.splitlines()[0]
    assert f"seed {CFG.llm.example_seed}," in head and CFG.llm.example_seed < CFG.eval.seed_base
    exs = parse_examples(text)
    # llm.n_examples at most: the generator picks among the slots whose best answer gains enough
    # (its header names each pick), fewer when the trace has fewer such slots
    assert 2 <= len(exs) <= CFG.llm.n_examples and len(exs) == len(re.findall(r"slot \d+ \(", head))
    answers = set()
    for ex in exs:
        rows = ex.data.split("\n")
        assert all(ROW.match(r) for r in rows), rows
        numbered = [r for r in rows if r[0].isdigit()]
        ans = json.loads(ex.answer)
        assert list(ans) == ["a", "r"] and len(ans["a"]) == min(CFG.llm.max_actions, len(numbered))
        assert len(set(ans["a"])) == len(ans["a"]) and all(1 <= n <= len(numbered) for n in ans["a"])
        parts = clauses(ans["r"])
        assert len(parts) == len(ans["a"])
        for n, part in zip(ans["a"], parts):
            row = numbered[n - 1]
            assert part["target"] == row.split()[1][:3] and part["reason"] in REASONS
        answers.add(tuple(ans["a"]))
    assert len(answers) > 1                 # the examples do not all give the same answer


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


def test_data_prompt_is_numbered_entries_and_the_history():
    inp = synthetic_input(5, CFG, n_vehicles=12)
    facts = slot_facts(inp, CFG)
    assert facts.failed and facts.n_failed == int(failed_mask(inp).sum())
    menu = build_menu(facts, CFG)
    data = PromptSet.load(CFG).data_text(menu, [3, 0, -1])
    rows = data.split("\n")
    assert all(ROW.match(r) for r in rows), rows
    assert [r.split()[0] for r in rows] == [str(n) for n in range(1, len(menu.entries) + 1)] + ["h"]
    assert rows[-1] == "h +3 0 -1"
    assert [f.late_s for f in facts.failed] == sorted((f.late_s for f in facts.failed), reverse=True)
    assert history_row([]) == "" and data_fields(menu)["rows"].split("\n")[-1][0] != "h"


def test_listing_is_capped_by_max_listed_and_menu_size_whatever_the_vehicle_count():
    cfg = dataclasses.replace(CFG, llm=dataclasses.replace(CFG.llm, max_listed=1, menu_size=2))
    inp = synthetic_input(5, cfg, n_vehicles=300)
    f = slot_facts(inp, cfg)
    assert len(f.failed) == 1 and f.n_failed > 1 and len(f.surplus) <= 1
    assert len(data_of(f, cfg, [1, 2, 3]).split("\n")) <= 3


@pytest.mark.parametrize("template", [None, CHATML])
def test_static_part_is_a_text_prefix_of_the_full_prompt_up_to_the_data(template):
    ps = PromptSet.load(CFG)
    sp = StaticPrefix.build(ps, ChatRenderer(template))
    data = data_of(slot_facts(synthetic_input(1, CFG), CFG))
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
