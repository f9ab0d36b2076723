"""``edgesched eval``: every method on held-out generated traces per load and seed (paper §V)."""

from __future__ import annotations

import shlex
import sys

import click

from edgesched.cli.common import cli_errors, config_options, load_config


def _default_methods() -> str:
    from edgesched.eval.methods import DEFAULT_METHODS

    return ",".join(DEFAULT_METHODS)


@click.command("eval")
@click.option("--loads", default="30,35,40,45,50", show_default=True, metavar="MB[,MB...]",
              help="Total task loads per slot, one trace per load and seed.")
@click.option("--seeds", "n_seeds", type=click.IntRange(min=1), default=3, show_default=True,
              help="Evaluation seeds per load: generator seeds eval.seed_base … (+N−1), never used in training.")
@click.option("--methods", default=_default_methods(), show_default=True, metavar="ID[,ID...]",
              help="Method ids (proposed, drl-resource, madqn-traj, full-madrl, maddpg-task, heuristic-macro, "
                   "socp-fixed-alt, madqn-fixed-alt) or trajectory+resources+offload+macro combinations.")
@click.option("-o", "--output", "out_dir", required=True, type=click.Path(file_okay=False),
              help="Output directory: results.csv, per_slot.csv, summary.json, figures (PNG).")
@click.option("--slots", type=click.IntRange(min=1), default=100, show_default=True, help="Slots per trace.")
@click.option("--jobs", type=click.IntRange(min=1), default=1, show_default=True,
              help="Worker processes for the method × load × seed cells (results identical to --jobs 1).")
@click.option("--report/--no-report", default=False, show_default=True, help="Also write DIR/report.md.")
@click.option("--artifacts", type=click.Path(file_okay=False), default=None,
              help="Where the generated traces and per-cell results MCAPs go  [default: DIR/artifacts]")
@click.option("--alloc-views/--no-alloc-views", default=True, show_default=True,
              help="Run the single-slot allocation views (eval.alloc_omega2 at eval.alloc_load_mb).")
@click.option("--replot", is_flag=True,
              help="Only redraw figures, summary and report from the files of a finished run in DIR (no replay).")
@click.option("--log-level", type=click.Choice(["debug", "info", "warning", "error"]), default="warning",
              show_default=True, help="Stage log lines below this level are dropped.")
@click.option("--progress/--no-progress", default=True, show_default=True)
@config_options
@cli_errors
def eval_cmd(loads: str, n_seeds: int, methods: str, out_dir: str, slots: int, jobs: int, report: bool,
             artifacts: str | None, alloc_views: bool, replot: bool, log_level: str, progress: bool, config_path: str | None,
             overrides: tuple[str, ...]) -> None:
    """Compare the paper's methods (and ours) on generated held-out traces.

    Writes DIR/results.csv (one row per method × load × seed), the figures of paper §V and,
    with --report, DIR/report.md with tables and the paper's qualitative findings checked.
    """
    from tqdm import tqdm

    from edgesched.eval.methods import EvalError, parse_methods
    from edgesched.eval.runner import replot as redraw
    from edgesched.eval.runner import run_eval

    cfg = load_config(config_path, overrides)
    if replot:
        try:
            res = redraw(cfg, out_dir, report=report)
        except EvalError as exc:
            raise click.UsageError(str(exc)) from exc
        click.echo(f"redrew {len(res.figures)} figures{' and report.md' if report else ''} in {res.out_dir}")
        return
    try:
        chosen = parse_methods(methods)
    except EvalError as exc:
        raise click.UsageError(str(exc)) from exc
    command = "edgesched eval " + " ".join(shlex.quote(a) for a in sys.argv[2:]) if len(sys.argv) > 2 else "edgesched eval"
    bar = tqdm(total=0, unit="cell", desc="eval", disable=not progress, file=sys.stderr, dynamic_ncols=True)

    def on_done(key: str, wall: float) -> None:
        bar.set_postfix_str(f"{key} {wall:.1f} s", refresh=False)
        bar.update(1)

    try:
        res = run_eval(cfg, chosen, loads, n_seeds, out_dir, slots=slots, jobs=jobs, artifacts=artifacts,
                       alloc_views=alloc_views, report=report, command=command,
                       progress=lambda n: bar.reset(total=n), on_done=on_done, log_level=log_level)
    except EvalError as exc:
        raise click.UsageError(str(exc)) from exc
    finally:
        bar.close()
    click.echo(f"wrote {res.out_dir}/results.csv ({len(res.rows)} rows), per_slot.csv, summary.json, "
               f"{len(res.figures)} figures{', report.md' if report else ''} in {res.wall_s:.0f} s")
    for c in res.checks:
        click.echo(f"  [{c['status']:>4}] {c['name']}")
