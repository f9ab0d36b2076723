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
@click.option("--vehicles", "vehicles", default=None, metavar="N[,N...]",
              help="Fleet dimension: vehicles per trace, e.g. 50,100  [default: fleet.n_vehicles].")
@click.option("--uavs", "uavs", default=None, metavar="N[,N...]",
              help="Fleet dimension: UAVs per trace, e.g. 5,10  [default: fleet.n_uavs].")
@click.option("--jobs", type=click.IntRange(min=1), default=None,
              help="local: worker processes for the cells [default: 1]; ray without --address: CPUs of the "
                   "in-process Ray [default: ray.num_cpus].  Results identical whatever the number.")
@click.option("--backend", type=click.Choice(["local", "ray"]), default="local", show_default=True,
              help="Where the cells run: this machine's processes, or one Ray task per cell.")
@click.option("--address", default=None, metavar="ADDR",
              help="--backend ray: join this Ray cluster (e.g. 10.0.0.1:6379 or auto) instead of starting one.")
@click.option("--resume", is_flag=True,
              help="Reuse the cells already finished in DIR/cells/ (same config, stages, slots); run only the rest.")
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
def eval_cmd(loads: str, n_seeds: int, methods: str, out_dir: str, slots: int, vehicles: str | None, uavs: str | None,
             jobs: int | None, backend: str, address: str | None, resume: bool, report: bool,
             artifacts: str | None, alloc_views: bool, replot: bool, log_level: str, progress: bool, config_path: str | None,
             overrides: tuple[str, ...]) -> None:
    """Compare the paper's methods (and ours) on generated held-out traces.

    Writes DIR/results.csv (one row per method × load × seed), the figures of paper §V and,
    with --report, DIR/report.md with tables and the paper's qualitative findings checked.
    """
    from tqdm import tqdm

    from edgesched.eval.methods import EvalError, parse_methods
    from edgesched.eval.runner import EvalFailed, run_eval
    from edgesched.eval.runner import replot as redraw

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

    def on_retry(key: str, attempt: int, error: str) -> None:
        click.echo(f"retrying {key} (attempt {attempt} failed: {error})", err=True)

    try:
        res = run_eval(cfg, chosen, loads, n_seeds, out_dir, slots=slots, jobs=jobs, artifacts=artifacts,
                       alloc_views=alloc_views, report=report, command=command,
                       progress=lambda n: bar.reset(total=n), on_done=on_done, log_level=log_level,
                       backend=backend, address=address, resume=resume, vehicles=vehicles, uavs=uavs,
                       on_retry=on_retry)
    except EvalError as exc:
        raise click.UsageError(str(exc)) from exc
    except EvalFailed as exc:
        bar.close()
        for f in exc.failed:
            click.echo(f"  [FAIL] {f['key']}: {f['attempts']} attempts, last error {f['error']}", err=True)
        raise click.ClickException(str(exc)) from None
    finally:
        bar.close()
    for key, n in res.retried.items():
        click.echo(f"  [retried] {key}: succeeded on attempt {n}")
    click.echo(f"wrote {res.out_dir}/results.csv ({len(res.rows)} rows), per_slot.csv, summary.json, "
               f"{len(res.figures)} figures{', report.md' if report else ''} in {res.wall_s:.0f} s")
    for c in res.checks:
        click.echo(f"  [{c['status']:>4}] {c['name']}")
