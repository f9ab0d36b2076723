"""``edgesched replay TRACE``: play a recorded trace through the pipeline."""

from __future__ import annotations

import sys

import click

from ..pipeline import StageChoice
from ..summary import format_table
from .common import cli_errors, config_options, load_config, stage_options


@click.command("replay")
@click.argument("trace", type=click.Path(dir_okay=False))
@config_options
@stage_options
@click.option("--slots", type=int, default=None, help="Replay only the first N slots.")
@click.option("--out", "out", type=click.Path(dir_okay=False), default=None,
              help="Results MCAP (channels `assignments` and `metrics`).")
@click.option("--summary-json", type=click.Path(dir_okay=False), default=None, help="Write the summary as JSON.")
@click.option("--learn/--no-learn", default=False, show_default=True,
              help="Online DDPG learning (reward decoupling); off keeps replay deterministic.")
@click.option("--quiet", "-q", is_flag=True, help="No per-slot lines.")
@cli_errors
def replay(trace: str, config_path: str | None, overrides: tuple[str, ...], trajectory: str, resources: str,
           offload: str, macro: str, seed: int, slots: int | None, out: str | None, summary_json: str | None,
           learn: bool, quiet: bool) -> None:
    """Play TRACE (an MCAP file) slot by slot through the scheduler, in-process.

    Prints one line per slot and the paper's metrics at the end.
    """
    from ..replay import run_replay, slot_line

    cfg = load_config(config_path, overrides)
    choice = StageChoice(trajectory=trajectory, resources=resources, offload=offload, macro=macro)
    options = {"resources": {"learn": learn, "seed": seed}, "macro": {"mode": "replay"}}

    def on_slot(res) -> None:
        if not quiet:
            click.echo(slot_line(res))

    def on_error(err) -> None:
        click.echo(str(err), err=True)

    try:
        summary = run_replay(trace, cfg, choice, seed=seed, slots=slots, out=out, summary_json=summary_json,
                             on_slot=on_slot, on_error=on_error, stage_options=options)
    except FileNotFoundError as exc:
        raise click.ClickException(str(exc)) from exc
    click.echo(f"\nedgesched replay {trace}  [{choice.trajectory} + {choice.resources} + {choice.macro} + {choice.offload}, seed {seed}]")
    click.echo(format_table(summary))
    sys.stdout.flush()
