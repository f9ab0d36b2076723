"""Options shared by the commands that run the pipeline (replay, serve, eval, train)."""

from __future__ import annotations

import functools
from typing import Any, Callable

import click

from edgesched.core.config import Config, ConfigError, load
from edgesched.core.contracts import StageError
from edgesched.pipeline import DEFAULTS, REGISTRIES

# Exit codes of the commands (an interface: scripts and CI read them).
EXIT_OK = 0
EXIT_FAILURE = 1        # a stage or the bus failed (a clear one-line error is printed)
EXIT_USAGE = 2          # bad options or config values (click's usage errors)
EXIT_INPUT = 3          # the input could not be used: nothing was replayed (missing, not MCAP, all damaged)
EXIT_PARTIAL = 4        # the run finished, but part of the input was damaged or invalid (counted)


def input_exit_code(slots_done: int, input_errors: int) -> int:
    """EXIT_INPUT when nothing ran, EXIT_PARTIAL when some input was bad, else EXIT_OK."""
    if slots_done == 0:
        return EXIT_INPUT
    return EXIT_PARTIAL if input_errors else EXIT_OK


def config_options(fn: Callable[..., Any]) -> Callable[..., Any]:
    """``--config FILE`` and repeatable ``--set section.key=value``."""
    fn = click.option("--set", "overrides", multiple=True, metavar="SECTION.KEY=VALUE",
                      help="Override one config value (repeatable), e.g. --set weights.omega2=0.02.")(fn)
    fn = click.option("--config", "config_path", type=click.Path(dir_okay=False), default=None,
                      help="TOML config file (see `edgesched config show`).")(fn)
    return fn


def stage_options(fn: Callable[..., Any]) -> Callable[..., Any]:
    """``--trajectory/--resources/--offload/--macro`` and ``--seed``."""
    opts = [
        click.option("--seed", type=int, default=0, show_default=True, help="Seed of the channel draws and of exploration."),
        click.option("--macro", type=click.Choice(sorted(REGISTRIES["macro"])), default=DEFAULTS["macro"],
                     show_default=True, help="Macro-adjustment stage."),
        click.option("--offload", type=click.Choice(sorted(REGISTRIES["offload"])), default=DEFAULTS["offload"],
                     show_default=True, help="Offloading-ratio stage."),
        click.option("--resources", type=click.Choice(sorted(REGISTRIES["resources"])), default=DEFAULTS["resources"],
                     show_default=True, help="Resource-block and power stage."),
        click.option("--trajectory", type=click.Choice(sorted(REGISTRIES["trajectory"])), default=DEFAULTS["trajectory"],
                     show_default=True, help="UAV trajectory stage."),
    ]
    for o in opts:
        fn = o(fn)
    return fn


def load_config(config_path: str | None, overrides: tuple[str, ...]) -> Config:
    try:
        return load(config_path, overrides)
    except ConfigError as exc:
        raise click.UsageError(str(exc)) from exc


def cli_errors(fn: Callable[..., Any]) -> Callable[..., Any]:
    """Turn the project's expected errors into clean one-line click errors."""
    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return fn(*args, **kwargs)
        except StageError as exc:
            raise click.ClickException(str(exc)) from exc
        except ConfigError as exc:
            raise click.UsageError(str(exc)) from exc
    return wrapper
