"""Prompt files: P_sys filled from the config, few-shot examples in sync with their
generator, a compact P_data, and a static part that is a prefix of every full prompt."""

import dataclasses
import json

import pytest

from edgesched.core.config import Config, from_dict
from edgesched.macro.facts import failed_mask, slot_facts, surplus_mask
from edgesched.macro.llm.make_examples import HEADER, build_examples
from edgesched.macro.llm.prompt import (
    CHATML,
    ChatRenderer,
    PromptError,
    PromptSet,
    StaticPrefix,
    format_examples,
    parse_examples,
    prompt_dir,
)
from edgesched.macro.llm.synthetic import synthetic_input

CFG = Config()


def test_system_prompt_carries_the_configured_power_bounds_and_rules():
    ps = PromptSet.load(CFG)
    assert f"[{CFG.channel.p_min_dbm:g}, {CFG.channel.p_max_dbm:g}] dBm" in ps.system
    assert "at least 1 RB" in ps.system and "transfer_rb" in ps.system and "update_power" in ps.system
    assert "$" not in ps.system
    other = from_dict({"channel": {"p_max_dbm": 20.0}})
    assert "[0, 20] dBm" in PromptSet.load(other).system


def test_examples_file_is_what_the_generator_writes():
    """prompts/examples.md must be regenerated (python -m edgesched.llm.make_examples) when
    the heuristic, the data template or the synthetic slots change."""
    ps = PromptSet.load(CFG)
    text = (prompt_dir(CFG) / "examples.md").read_text()
    fresh = format_examples(build_examples(CFG, CFG.llm.n_examples, CFG.llm.example_seed, prompts=ps), HEADER)
    assert text == fresh
    exs = parse_examples(text)
    assert len(exs) == CFG.llm.n_examples
    kinds = set()
    for ex in exs:
        ans = json.loads(ex.answer)
        assert list(ans) == ["actions", "rationale"]
        kinds |= {a["type"] for a in ans["actions"]}
        assert ex.data.startswith("failed=[")
    assert kinds == {"transfer_rb", "update_power"}


def test_parse_examples_rejects_malformed_files():
    with pytest.raises(PromptError):
        parse_examples("## Example 1\n### data\nx\n")
    with pytest.raises(PromptError):
        parse_examples("## Example 1\n### data\nx\n### answer\n{not json\n")


def test_data_prompt_is_compact_json_of_failed_and_surplus_tasks():
    inp = synthetic_input(5, CFG, n_vehicles=12)
    facts = slot_facts(inp, CFG)
    assert facts.failed and facts.n_failed == int(failed_mask(inp).sum())
    data = PromptSet.load(CFG).data_text(facts)
    lines = data.split("\n")
    assert lines[0].startswith("failed=") and lines[1].startswith("surplus=")
    failed = json.loads(lines[0][len("failed="):])
    surplus = json.loads(lines[1][len("surplus="):])
    assert [f["vehicle"] for f in failed] == [f.vehicle for f in facts.failed]
    assert failed == sorted(failed, key=lambda f: -f["xi"])
    assert all(f["xi"] > 0 for f in failed)
    for s in surplus:   # only donor links (> 1 RB) are listed
        assert all(v[0] > 1 for k, v in s.items() if k in ("v2i", "g2a"))
    assert " " not in data.replace("\n", "")
    sm = surplus_mask(inp, CFG.llm.surplus_slack_s)
    assert len(surplus) == min(int(sm.sum()), CFG.llm.max_listed)


def test_listing_is_capped_by_max_listed():
    cfg = dataclasses.replace(CFG, llm=dataclasses.replace(CFG.llm, max_listed=1))
    inp = synthetic_input(5, cfg, n_vehicles=30)
    f = slot_facts(inp, cfg)
    assert len(f.failed) == 1 and f.n_failed > 1


@pytest.mark.parametrize("template", [None, CHATML])
def test_static_part_is_a_text_prefix_of_the_full_prompt(template):
    ps = PromptSet.load(CFG)
    sp = StaticPrefix.build(ps, ChatRenderer(template))
    data = ps.data_text(slot_facts(synthetic_input(1, CFG), CFG))
    static, suffix = sp.split(data)
    assert static == sp.text and sp.full_text(data) == static + suffix
    assert suffix.startswith("<|im_start|>user\n") and suffix.endswith("<|im_start|>assistant\n")
    assert data in suffix
    assert sp.text.count("<|im_start|>assistant") == len(ps.examples)


def test_a_template_that_breaks_the_prefix_is_refused():
    bad = "{% for m in messages %}{{ m['content'] }}{% endfor %}{% if add_generation_prompt %}!{% endif %}"
    tricky = ("{% for m in messages %}{% if loop.last %}LAST{% endif %}{{ m['content'] }}{% endfor %}")
    ps = PromptSet.load(CFG)
    StaticPrefix.build(ps, ChatRenderer(bad)).split("x")      # fine: appends only
    with pytest.raises(PromptError):
        StaticPrefix.build(ps, ChatRenderer(tricky)).split("x")
