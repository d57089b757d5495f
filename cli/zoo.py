"""`gmpp zoo list` / `gmpp zoo show NAME`: the model zoo (trained models and recipes) and the registered
architectures.

Examples:
    gmpp zoo list                                  # zoo entries: model, held-out hands, status
    gmpp zoo list --architectures                  # every registered model with its parameter count
    gmpp zoo show geomatchpp_holdout_shadowhand    # an entry: data, command, paper numbers, weights
    gmpp zoo show geomatchpp_small --json          # an architecture: configuration and inputs
"""

from __future__ import annotations

import typer
from rich.table import Table

from cli.common import console, handles_errors, print_json

app = typer.Typer(help="Trained models (zoo entries) and registered architectures.", no_args_is_help=True)


def _architectures() -> list[dict]:
    import torch

    from gmpp_models.registry import create_model, get_variant, list_models

    rows = []
    for name in list_models():
        with torch.device("meta"):  # parameter counts without allocating weights
            model = create_model(name)
        variant = get_variant(name)
        rows.append(
            {
                "name": name,
                "family": variant.family,
                "size": variant.size,
                "parameters": model.num_parameters(),
                "trainable": model.num_parameters(trainable_only=True),
                "description": variant.description,
            }
        )
    return rows


@app.command("list")
@handles_errors
def list_entries(
    architectures: bool = typer.Option(False, "--architectures", help="List registered architectures instead of zoo entries."),
    json: bool = typer.Option(False, "--json", help="Print JSON."),
):
    """List zoo entries (or, with --architectures, the registered models)."""
    if architectures:
        rows = _architectures()
        if json:
            print_json(rows)
            return
        table = Table(title=f"{len(rows)} registered architectures")
        for column in ("name", "family", "size", "parameters", "trainable", "description"):
            table.add_column(column, justify="right" if column in ("parameters", "trainable") else "left")
        for row in rows:
            table.add_row(row["name"], row["family"], row["size"], f"{row['parameters']:,}", f"{row['trainable']:,}", row["description"])
        console.print(table)
        return
    from gmpp_models.zoo import list_zoo, zoo_dir

    entries = list_zoo()
    if json:
        print_json([{**e.to_dict(), "status": e.status} for e in entries])
        return
    table = Table(title=f"{len(entries)} zoo entries in {zoo_dir()}")
    for column in ("name", "model", "split", "held out", "status"):
        table.add_column(column)
    for e in entries:
        table.add_row(e.name, e.model, e.data.get("split", ""), ", ".join(e.data.get("held_out_hands", [])) or "-", e.status)
    console.print(table)
    console.print("recipe = no weights yet: `gmpp zoo show NAME` prints the command that trains it")


@app.command("show")
@handles_errors
def show(name: str = typer.Argument(..., help="Zoo entry or registered architecture."), json: bool = typer.Option(False, "--json", help="Print JSON.")):
    """Show a zoo entry (data, command, paper numbers, weights) or an architecture (configuration, inputs)."""
    from gmpp_models.registry import is_model
    from gmpp_models.zoo import get_zoo_entry, zoo_dir

    if is_model(name):
        _show_architecture(name, json)
        return
    entry = get_zoo_entry(name)
    data = {**entry.to_dict(), "status": entry.status}
    if entry.status == "available":
        data["folder"] = str(zoo_dir() / entry.weights)
    if json:
        print_json(data)
        return
    console.print(f"[bold]{entry.name}[/] ({entry.model}, {entry.status}): {entry.description}")
    console.print(f"paper: {entry.paper}")
    console.print(
        f"data: split {entry.data.get('split')}, hands {', '.join(entry.data.get('hands', []))}, held out {', '.join(entry.data.get('held_out_hands', [])) or 'none'}"
    )
    console.print(f"      {entry.data.get('dataset', '')}")
    if entry.depends_on:
        console.print(f"needs first: {', '.join(entry.depends_on)}")
    console.print(f"command: {entry.command}", soft_wrap=True)
    if entry.reference_results:
        console.print(f"paper reports: {entry.reference_results}")
    if entry.metrics:
        console.print(f"gmpp metrics: {entry.metrics}")
    console.print(f"licence: {entry.license}")
    if entry.status == "available":
        console.print(f"weights: {data['folder']} (load with from_pretrained('zoo:{entry.name}'))")
    elif entry.url:
        console.print(f"weights: download {entry.url} into {zoo_dir() / (entry.weights or entry.name)}")
    if entry.notes:
        console.print(entry.notes)


def _show_architecture(name: str, as_json: bool) -> None:
    import torch

    from gmpp_models.registry import create_model, get_variant

    variant = get_variant(name)
    with torch.device("meta"):
        model = create_model(name)
    data = {
        "name": name,
        "family": variant.family,
        "size": variant.size,
        "description": variant.description,
        "parameters": model.num_parameters(),
        "trainable": model.num_parameters(trainable_only=True),
        "config": model.config.to_dict(),
        "inputs": {k: list(v) for k, v in model.config.input_features().items()},
    }
    if as_json:
        print_json(data)
        return
    console.print(f"[bold]{name}[/] ({variant.family}, {variant.size} size): {variant.description}")
    console.print(f"{data['parameters']:,} parameters, {data['trainable']:,} trainable")
    table = Table(title="configuration")
    table.add_column("field")
    table.add_column("value")
    for key, value in data["config"].items():
        table.add_row(key, str(value))
    console.print(table)
    console.print("inputs: " + ", ".join(f"{k} {tuple(v)}" for k, v in data["inputs"].items()), soft_wrap=True)
