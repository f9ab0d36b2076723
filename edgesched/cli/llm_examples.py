"""``edgesched llm-examples``: write the few-shot examples P_eg (``edgesched.eval.examples``)."""

from __future__ import annotations

import json
from pathlib import Path

import click

from edgesched.cli.common import cli_errors, config_options, load_config


@click.command("llm-examples")
@config_options
@click.option("-o", "--out", type=click.Path(dir_okay=False), default=None,
              help="Output file  [default: <llm.prompt_dir>/examples.md].")
@click.option("--n", "n", type=click.IntRange(min=1), default=None, help="Examples [llm.n_examples].")
@click.option("--seed", type=int, default=None, help="Generator seed of the example trace [llm.example_seed].")
@click.option("--load", "load_mb", type=click.FloatRange(min=0), default=None, help="Task load, Mb per slot [llm.example_load_mb].")
@click.option("--slots", type=click.IntRange(min=1), default=60, show_default=True, help="Slots of the example trace.")
@click.option("--progress/--no-progress", default=True, show_default=True)
@cli_errors
def llm_examples(config_path: str | None, overrides: tuple[str, ...], out: str | None, n: int | None, seed: int | None,
                 load_mb: float | None, slots: int, progress: bool) -> None:
    """Few-shot examples from real generated slots: a generated training trace played
    through the default pipeline, each called slot answered by a search in the LLM's reply
    language (the teacher); the examples cover the kinds of answer."""
    from tqdm import tqdm

    from edgesched.eval.examples import build_examples, write_examples
    from edgesched.macro.llm.prompt import EXAMPLES_FILE, prompt_dir

    cfg = load_config(config_path, overrides)
    path = Path(out) if out else prompt_dir(cfg) / EXAMPLES_FILE
    with tqdm(total=slots, desc="example slots", unit="slot", disable=not progress, leave=False) as bar:
        examples, meta = build_examples(cfg, n, seed, load_mb, slots, progress=lambda _s: bar.update(1))
    write_examples(path, examples, meta)
    click.echo(f"wrote {len(examples)} examples to {path}: " + json.dumps(meta["picked"]))
    want = int(cfg.llm.n_examples if n is None else n)
    if len(examples) < want:
        click.echo(f"note: {len(examples)} of {want} examples — only {len(examples)} of the trace's {slots} slots have an "
                   "answer that gains enough; --slots gives the generator more to choose from", err=True)
