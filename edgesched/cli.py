"""The ``edgesched`` command line.  Each command lives in its own module under
``edgesched/commands``; this file only assembles the group."""

from __future__ import annotations

import importlib

import click

from . import __version__

# (module under edgesched.commands, attribute) — one entry per top-level command.
COMMANDS = [
    ("replay", "replay"),
    ("serve", "serve"),
    ("serve", "router"),
    ("record", "record"),
    ("trace", "trace"),
    ("train", "train"),
    ("plot", "plot"),
    ("profile_llm", "profile_llm"),
    ("evaluate", "eval_cmd"),
    ("config_cmd", "config"),
]


@click.group(context_settings={"help_option_names": ["-h", "--help"], "max_content_width": 100})
@click.version_option(__version__, prog_name="edgesched")
def main() -> None:
    """Edge scheduler for multi-UAV-assisted vehicular networks.

    Every 1 s slot: UAV trajectories (SOCP), resource blocks and powers (DDPG), offloading
    ratios (LP), an LLM macro-adjustment of failed and surplus tasks, and a second LP.
    """


for _mod, _attr in COMMANDS:
    try:
        _m = importlib.import_module(f"edgesched.commands.{_mod}")
    except ModuleNotFoundError as _exc:  # a command whose module has not landed yet
        if _exc.name != f"edgesched.commands.{_mod}":
            raise
        continue
    main.add_command(getattr(_m, _attr))


if __name__ == "__main__":
    main()
