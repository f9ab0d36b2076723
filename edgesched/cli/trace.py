"""``edgesched trace generate|info``: synthetic MCAP input traces."""

from __future__ import annotations

import json
import math
import sys

import click

from edgesched.core.config import ConfigError, load


def _parse_loads(text: str) -> list[float]:
    try:
        loads = [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise click.BadParameter(f"expected a number or a comma list of numbers, got {text!r}", param_hint="--load") from None
    if not loads or any(not math.isfinite(x) or x < 0 for x in loads):
        raise click.BadParameter(f"loads must be finite and >= 0, got {text!r}", param_hint="--load")
    return loads


@click.group("trace")
def trace() -> None:
    """Generate and inspect MCAP input traces (topics vehicles, tasks, uavs)."""


@trace.command("generate")
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False, writable=True), help="MCAP file to write")
@click.option("--slots", type=click.IntRange(min=1), default=300, show_default=True, help="number of slots (fleet.slot_s each)")
@click.option("--vehicles", type=click.IntRange(min=1), default=None, help="vehicles M  [default: fleet.n_vehicles]")
@click.option("--uavs", type=click.IntRange(min=0), default=None, help="UAVs U  [default: fleet.n_uavs]")
@click.option("--load", "load_text", default=None, metavar="MB[,MB...]",
              help="total task load per slot in Mb; a comma list steps evenly through the slots "
                   "[default: tasks.load_mb]")
@click.option("--seed", type=int, default=0, show_default=True, help="seeds 1 and 2 are reserved for traces/dense|sparse.mcap")
@click.option("--config", "config_path", type=click.Path(dir_okay=False), default=None, help="TOML config file")
@click.option("--set", "overrides", multiple=True, metavar="SECTION.KEY=VALUE", help="config override (repeatable)")
@click.option("--progress/--no-progress", default=True, show_default=True)
def generate(output: str, slots: int, vehicles: int | None, uavs: int | None, load_text: str | None, seed: int,
             config_path: str | None, overrides: tuple[str, ...], progress: bool) -> None:
    """Write a synthetic trace: vehicle mobility, per-slot tasks and UAV positions."""
    from edgesched.io.generate import generate_trace

    try:
        cfg = load(config_path, overrides)
    except ConfigError as exc:
        raise click.ClickException(f"config: {exc}") from None
    loads = _parse_loads(load_text) if load_text is not None else [cfg.tasks.load_mb]
    try:
        info = generate_trace(output, cfg, slots, vehicles or cfg.fleet.n_vehicles,
                              cfg.fleet.n_uavs if uavs is None else uavs, loads, seed,
                              progress=progress and sys.stderr.isatty())
    except (ValueError, OSError) as exc:
        raise click.ClickException(str(exc)) from None
    lm = info["load_mb"]
    click.echo(f"wrote {info['path']}: {info['slots']} slots, {info['messages']} messages, {info['bytes']} bytes, "
               f"load {lm['min']:g}..{lm['max']:g} Mb (mean {lm['mean']:g})")


@trace.command("info")
@click.argument("path", type=click.Path(dir_okay=False))
@click.option("--json", "as_json", is_flag=True, help="print the summary as JSON")
def info(path: str, as_json: bool) -> None:
    """Summarise a trace: slots, duration, fleet, load, schemas, metadata and errors.

    Exit status 1 if the file holds bad input (every error is listed)."""
    from edgesched.io.trace import trace_info

    try:
        d = trace_info(path)
    except FileNotFoundError as exc:
        raise click.ClickException(str(exc)) from None
    if as_json:
        click.echo(json.dumps(d, sort_keys=True, indent=2))
    else:
        def mm(x: dict | None, unit: str = "") -> str:
            return "-" if x is None else f"min {x['min']:g} / mean {x['mean']:g} / max {x['max']:g}{unit}"

        click.echo(f"{d['path']}  ({d['bytes']} bytes)")
        span = f" (slots {d['first_slot']}..{d['last_slot']})" if d["slots"] else ""
        click.echo(f"  slots     {d['slots']}{span}, duration {d['duration_s']:g} s")
        click.echo(f"  vehicles  {mm(d['vehicles'])}")
        click.echo(f"  uavs      {mm(d['uavs'])}")
        click.echo(f"  load      {mm(d['load_mb'], ' Mb')}")
        click.echo("  topics")
        for topic, t in sorted(d["topics"].items()):
            ours = t["schema_current_version"] is not None
            note = "" if t["schema_current"] or not ours else "  (differs from the installed schema)"
            version = f" v{t['schema_version']}" if ours else (
                "  (Foxglove's schema)" if str(t["schema"]).startswith("foxglove.") else "  (not an edgesched schema)")
            click.echo(f"    {topic:<12} {t['messages']:>6} msgs  {t['schema']}{version} "
                       f"[{t['schema_encoding']}/{t['message_encoding']}]{note}")
        click.echo("  metadata")
        for name, rec in sorted(d["metadata"].items()):
            if name == "config":
                click.echo(f"    config: hash {rec.get('hash', '?')} ({len(rec.get('json', ''))} chars)")
            else:
                click.echo(f"    {name}: " + ", ".join(f"{k}={v}" for k, v in sorted(rec.items())))
        n = len(d["errors"])
        click.echo(f"  errors    {n}" + (f"  {d['error_counts']}" if n else ""))
        from edgesched.io.schemas import InputError

        for e in d["errors"]:
            click.echo("    " + str(InputError(e["kind"], e["message"], slot=e["slot"], field=e["field"],
                                               topic=e["topic"])))
    if d["errors"]:
        sys.exit(1)
