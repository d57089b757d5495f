"""gmpp_models: GeoMatch++ and its baselines, training, checkpoints and the model zoo.

    from gmpp_models import create_model, list_models, from_pretrained
    list_models()                                        # registered architectures (paper and _small sizes)
    model = create_model("geomatchpp_small")             # config overrides as keyword arguments
    out = model(batch)                                   # contact_logits (B, S_O, N), ar_logits (B, S_O, N-1)
    contacts = model.predict_contacts(batch, ranks=(0, 20, 50, 100))
    model.save_pretrained("runs/x/model"); same = from_pretrained("runs/x/model")

Names are imported on first use, so listing models needs no torch.
"""

import importlib

_LAZY = {
    "create_model": "registry",
    "list_models": "registry",
    "is_model": "registry",
    "model_config": "registry",
    "get_variant": "registry",
    "from_pretrained": "pretrained",
    "save_pretrained": "pretrained",
    "load_pretrained_config": "pretrained",
    "check_dataset_compatible": "pretrained",
    "GraspModel": "modeling",
    "Encoding": "modeling",
    "ContactPrediction": "modeling",
    "GraspModelConfig": "configuration",
    "list_zoo": "zoo",
    "get_zoo_entry": "zoo",
}

__all__ = [*_LAZY]


def __getattr__(name: str):
    if name in _LAZY:
        return getattr(importlib.import_module(f"gmpp_models.{_LAZY[name]}"), name)
    raise AttributeError(f"module 'gmpp_models' has no attribute {name!r}")
