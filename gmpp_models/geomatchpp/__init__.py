"""GeoMatch++: configuration (no torch) and model (imported on first use)."""

from gmpp_models.geomatchpp.configuration_geomatchpp import GeoMatchPPConfig

__all__ = ["GeoMatchPP", "GeoMatchPPConfig"]


def __getattr__(name: str):
    if name == "GeoMatchPP":
        from gmpp_models.geomatchpp.modeling_geomatchpp import GeoMatchPP

        return GeoMatchPP
    raise AttributeError(f"module 'gmpp_models.geomatchpp' has no attribute {name!r}")
