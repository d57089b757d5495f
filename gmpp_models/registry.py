"""The model registry (timm-style): model families and their named variants.

A *family* is a configuration class plus a model class (e.g. `geomatchpp`: `GeoMatchPPConfig`,
`GeoMatchPP`). A *variant* is a registered set of arguments over a family (`geomatchpp_small`,
`geomatchpp_joints`, ...), so sizes and ablations are data, not copied classes. Every variant comes in two
sizes: the paper's dimensions (`NAME`) and a CPU-sized one (`NAME_small`, for tests and the demo).

    from gmpp_models import create_model, list_models
    list_models("geomatchpp*")
    model = create_model("geomatchpp_small", temperature=0.5)   # overrides any config field

Configuration modules register their families and variants when imported; model modules (torch) are
imported only when a model is built.
"""

from __future__ import annotations

import fnmatch
import importlib
from dataclasses import dataclass, field
from typing import Any

from gmpp_data.errors import ConfigError

# modules whose import registers families and variants (configuration only: no torch)
_CONFIG_MODULES = ("gmpp_models.geomatch.configuration_geomatch", "gmpp_models.geomatchpp.configuration_geomatchpp")

# the CPU size: narrow encoders and heads, one attention head (fields a family lacks are skipped)
SMALL_SIZE = {"gcn_hidden": 64, "embed_dim": 64, "proj_dim": 16, "ar_hidden": 64, "num_heads": 1, "ff_dim": 128}


@dataclass(frozen=True)
class Family:
    name: str
    config_class: type
    model_path: str  # "module:Class", imported on first use


@dataclass(frozen=True)
class Variant:
    name: str
    family: str
    description: str
    args: dict[str, Any] = field(default_factory=dict)
    size: str = "paper"


_FAMILIES: dict[str, Family] = {}
_VARIANTS: dict[str, Variant] = {}
_loaded = False


def _ensure_loaded() -> None:
    global _loaded
    if not _loaded:
        _loaded = True
        for module in _CONFIG_MODULES:
            importlib.import_module(module)


def register_family(config_class: type, model_path: str) -> None:
    """Register a family under its config's `model_type`, with its model class as "module:Class"."""
    name = config_class.model_type
    if not name or (name in _FAMILIES and _FAMILIES[name].config_class is not config_class):
        raise ValueError(f"model family '{name}' has no model_type or is registered twice")
    _FAMILIES[name] = Family(name, config_class, model_path)


def register_variant(name: str, family: str, description: str, **args) -> None:
    """Register `name` (paper size) and `name_small` (SMALL_SIZE) as argument sets over `family`."""
    if family not in _FAMILIES:
        raise ValueError(f"register family '{family}' before its variants")
    known = {f for f in _FAMILIES[family].config_class.__dataclass_fields__}
    small = {k: v for k, v in SMALL_SIZE.items() if k in known}
    for variant in (
        Variant(name, family, description, dict(args), "paper"),
        Variant(f"{name}_small", family, f"{description} (CPU size)", {**args, **small}, "small"),
    ):
        if variant.name in _VARIANTS:
            raise ValueError(f"model '{variant.name}' registered twice")
        _VARIANTS[variant.name] = variant


def list_models(filter: str = "*", family: str | None = None, size: str | None = None) -> list[str]:
    """Registered model names matching a shell-style pattern (and optionally a family / size), sorted."""
    _ensure_loaded()
    return sorted(
        name for name, v in _VARIANTS.items() if fnmatch.fnmatch(name, filter) and (family is None or v.family == family) and (size is None or v.size == size)
    )


def is_model(name: str) -> bool:
    _ensure_loaded()
    return name in _VARIANTS


def get_variant(name: str) -> Variant:
    _ensure_loaded()
    if name not in _VARIANTS:
        close = fnmatch.filter(_VARIANTS, f"*{name.split('_')[0]}*")[:6]
        hint = f" (did you mean {', '.join(close)}?)" if close else ""
        raise ConfigError(f"unknown model '{name}'{hint}; `gmpp zoo list --architectures` lists them: {', '.join(sorted(_VARIANTS))}")
    return _VARIANTS[name]


def get_family(name: str) -> Family:
    _ensure_loaded()
    if name not in _FAMILIES:
        raise ConfigError(f"unknown model type '{name}' (known: {', '.join(sorted(_FAMILIES))})")
    return _FAMILIES[name]


def model_config(name: str, **overrides):
    """The configuration of a registered variant, with field overrides (validated)."""
    variant = get_variant(name)
    config_class = get_family(variant.family).config_class
    unknown = sorted(set(overrides) - set(config_class.__dataclass_fields__))
    if unknown:
        raise ConfigError(f"model '{name}': unknown option(s) {', '.join(unknown)} (options: {', '.join(sorted(config_class.__dataclass_fields__))})")
    return config_class(**{**variant.args, **overrides})


def model_class(family: str) -> type:
    module, _, attribute = get_family(family).model_path.partition(":")
    return getattr(importlib.import_module(module), attribute)


def create_model(name_or_config, **overrides):
    """Build a model from a registered name (with config overrides) or from a configuration object.

    The model records the variant it was built from (`model.variant`), which save_pretrained writes.
    """
    if isinstance(name_or_config, str):
        config, variant = model_config(name_or_config, **overrides), name_or_config
    else:
        config = name_or_config.replace(**overrides) if overrides else name_or_config
        variant = None
    model = model_class(config.model_type)(config)
    model.variant = variant
    return model
