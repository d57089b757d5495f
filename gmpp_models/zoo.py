"""The model zoo: small metadata records (in the spirit of timm's PretrainedCfg) describing trained models.

Each entry is `zoo/<name>.json` (override the folder with $GMPP_ZOO): which registered architecture, what
data it needs (hands, held-out hands, split, preprocessing), the exact command that produces it, what the
paper reports for that configuration, the licence, and where its weights are once published: a checkpoint
folder `zoo/<name>/` (config.json + model.safetensors + README.md, checked against the entry's sha256) or
a URL to download that folder from. An entry without weights is a recipe: `gmpp zoo show NAME` prints the
command to train it. `from_pretrained("zoo:NAME")` loads an entry's weights.

Adding an entry: train (`gmpp train ... --out runs/x`), copy `runs/x/model/` to `zoo/<name>/`, and write
`zoo/<name>.json` with `"weights": "<name>"` and the sha256 of `model.safetensors` (`gmpp zoo show NAME`
recomputes and checks it; tests validate every entry).
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field, fields
from pathlib import Path

from gmpp_data.errors import GmppError
from gmpp_data.paths import sha256_file

REQUIRED = ("name", "model", "description", "paper", "license", "data", "command")


def zoo_dir() -> Path:
    """The folder of zoo entries: $GMPP_ZOO, else the installed package `gmpp_zoo` (the repository's zoo/ folder,
    which a wheel carries as package data, and an editable install maps to the checkout's zoo/)."""
    if "GMPP_ZOO" in os.environ:
        return Path(os.environ["GMPP_ZOO"])
    import importlib.util

    spec = importlib.util.find_spec("gmpp_zoo")
    if spec is not None and spec.submodule_search_locations:
        return Path(next(iter(spec.submodule_search_locations)))
    return Path(__file__).resolve().parents[1] / "zoo"  # a checkout on sys.path without installing it


@dataclass(frozen=True)
class ZooEntry:
    """One zoo record.

    name: entry name (= file stem); model: registered architecture; description; paper: what it reproduces;
    license: of the weights (and a note on the data's); data: {"dataset", "split", "hands", "held_out_hands",
    "preprocess": {...PreprocessConfig fields}}; command: the `gmpp train` line that produces it (run after
    `depends_on` entries); weights: checkpoint folder name under the zoo folder, or None; sha256: of its
    model.safetensors; url: where the folder can be downloaded (manual); metrics: measured by gmpp;
    reference_results: what the paper reports for this configuration; notes.
    """

    name: str
    model: str
    description: str
    paper: str
    license: str
    data: dict
    command: str
    depends_on: tuple[str, ...] = ()
    weights: str | None = None
    sha256: str | None = None
    url: str | None = None
    metrics: dict = field(default_factory=dict)
    reference_results: dict = field(default_factory=dict)
    notes: str = ""

    @property
    def status(self) -> str:
        if self.weights and (zoo_dir() / self.weights / "model.safetensors").is_file():
            return "available"
        if self.url:
            return "download"
        return "recipe"

    def to_dict(self) -> dict:
        return {f.name: list(getattr(self, f.name)) if isinstance(getattr(self, f.name), tuple) else getattr(self, f.name) for f in fields(self)}


def load_entry(path: Path) -> ZooEntry:
    """Read and validate one entry file (one-line GmppError on any problem)."""
    from gmpp_models.registry import is_model

    path = Path(path)
    try:
        raw = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise GmppError(f"{path}: unreadable zoo entry ({error})") from None
    if not isinstance(raw, dict):
        raise GmppError(f"{path}: a zoo entry must be a JSON object")
    known = {f.name for f in fields(ZooEntry)}
    missing, unknown = [k for k in REQUIRED if k not in raw], sorted(set(raw) - known)
    if missing or unknown:
        raise GmppError(
            f"{path}: {'missing ' + ', '.join(missing) if missing else ''}{'; ' if missing and unknown else ''}{'unknown ' + ', '.join(unknown) if unknown else ''}"
        )
    if raw["name"] != path.stem:
        raise GmppError(f"{path}: name '{raw['name']}' differs from the file name")
    if not is_model(raw["model"]):
        raise GmppError(f"{path}: model '{raw['model']}' is not a registered architecture")
    raw["depends_on"] = tuple(raw.get("depends_on", ()))
    return ZooEntry(**raw)


def list_zoo() -> list[ZooEntry]:
    folder = zoo_dir()
    return [load_entry(p) for p in sorted(folder.glob("*.json"))] if folder.is_dir() else []


def get_zoo_entry(name: str) -> ZooEntry:
    path = zoo_dir() / f"{name}.json"
    if not path.is_file():
        names = [e.name for e in list_zoo()]
        raise GmppError(f"no zoo entry '{name}' (entries: {', '.join(names) or 'none'})")
    return load_entry(path)


def zoo_weights(name: str) -> Path:
    """The checkpoint folder of an entry, after checking its sha256; refuses recipes with their command."""
    entry = get_zoo_entry(name)
    if entry.status != "available":
        where = f"download {entry.url} into {zoo_dir() / (entry.weights or name)}" if entry.url else f"train it: {entry.command}"
        raise GmppError(f"zoo entry '{name}' has no weights here yet; {where}")
    folder = zoo_dir() / entry.weights
    if entry.sha256 and sha256_file(folder / "model.safetensors") != entry.sha256:
        raise GmppError(f"{folder / 'model.safetensors'}: sha256 differs from zoo entry '{name}' (corrupt or replaced)")
    return folder
