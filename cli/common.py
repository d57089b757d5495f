"""What every command shares: turning library errors into one-line messages with exit code 2, JSON output."""

from __future__ import annotations

import functools
import json
import sys

import typer
from rich.console import Console

from gmpp_data.errors import GmppError

console = Console(width=None if sys.stdout.isatty() else 160)
error_console = Console(stderr=True)


def print_error(message: str) -> None:
    """The one-line `error: <message>` every failure prints on stderr."""
    error_console.print(f"[bold red]error:[/] {message}", highlight=False, soft_wrap=True)


def handles_errors(command):
    """Print a GmppError as `error: <message>` on stderr and exit with code 2, without a traceback."""

    @functools.wraps(command)
    def wrapper(*args, **kwargs):
        try:
            return command(*args, **kwargs)
        except GmppError as error:
            print_error(str(error))
            raise typer.Exit(2) from None
        except KeyboardInterrupt:
            error_console.print("interrupted")
            raise typer.Exit(130) from None

    return wrapper


RAY_HELP = ("Run the tasks on a Ray cluster instead of --workers processes, same output: auto (the cluster this machine "
            "joined, or $RAY_ADDRESS), HOST:PORT of the head, or ray://HOST:10001 (docs/cluster.md).")


def print_json(data) -> None:
    sys.stdout.write(json.dumps(data, indent=2, default=str) + "\n")


def split_names(values: list[str] | None) -> list[str] | None:
    """Names from a repeated option, each value possibly a comma-separated list; None when none were given."""
    if not values:
        return None
    return [name.strip() for value in values for name in value.split(",") if name.strip()]
