"""GeoMatch: configuration (no torch) and model (imported on first use)."""

from gmpp_models.geomatch.configuration_geomatch import GeoMatchConfig

__all__ = ["GeoMatch", "GeoMatchConfig"]


def __getattr__(name: str):
    if name == "GeoMatch":
        from gmpp_models.geomatch.modeling_geomatch import GeoMatch

        return GeoMatch
    raise AttributeError(f"module 'gmpp_models.geomatch' has no attribute {name!r}")
