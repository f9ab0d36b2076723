"""``edgesched config show|dump``: every constant with its value and source."""

from __future__ import annotations

import json

import click

from edgesched.cli.common import config_options, load_config
from edgesched.core import config as config_mod


@click.group("config")
def config() -> None:
    """Inspect the effective configuration."""


@config.command("show")
@config_options
@click.option("--json", "as_json", is_flag=True, help="JSON rows instead of a table.")
def show(config_path: str | None, overrides: tuple[str, ...], as_json: bool) -> None:
    """Every constant: key, value, unit and source."""
    cfg = load_config(config_path, overrides)
    rows = config_mod.describe(cfg)
    if as_json:
        click.echo(json.dumps(rows, indent=1))
        return
    kw = max(len(r["key"]) for r in rows)
    for r in rows:
        val = f"{r['value']}{(' ' + r['unit']) if r['unit'] else ''}"
        click.echo(f"{r['key']:<{kw}}  {val:<22}  {r['source']}")
    click.echo(f"\nconfig hash {config_mod.config_hash(cfg)}")


@config.command("dump")
@config_options
def dump(config_path: str | None, overrides: tuple[str, ...]) -> None:
    """The effective config as TOML (a starting point for --config)."""
    click.echo(config_mod.to_toml(load_config(config_path, overrides)), nl=False)
