"""Model cards: the README.md of every checkpoint folder, generated from its config.json content.

A card says what the model is (type, variant, parameters, inputs), what it was trained on (dataset,
preprocessing, split, hands held out, objects), how (the command, optimiser, losses, validation carve,
encoder initialisation), how well (last-epoch metrics), and how each of the decisions A1-A22
(docs/decisions.md) is implemented in *this* model, with the deviations.
"""

from __future__ import annotations

import json

from gmpp_models.defaults import GEOMATCH_RANKS


def _join(values) -> str:
    values = list(values or [])
    return ", ".join(str(v) for v in values) if values else "none"


NO_MORPHOLOGY = "n/a (GeoMatch has no morphology branch)"
# decision rows, in card order; the family's config writes the rows that depend on its parts (card_decisions)
DECISION_ROWS = (
    "A1 token axis",
    "A2 projections",
    "A3 keypoint 0",
    "A4 morphology GCN",
    "A5 hidden layers",
    "A6 gripper sampling",
    "A7 rest pose",
    "A8 contact logits",
    "A9 padding",
    "A10-A13 morphology data",
    "A14 diversity",
    "A15 encoder source",
    "A16 what is frozen",
    "A17 model selection",
    "A18 point-cloud-only",
    "A19 joint features",
    "A20 training details",
    "A21 data count",
    "A22 keypoint 0",
)


def decisions(config, data: dict | None, training: dict | None, encoder_init: dict | None) -> list[tuple[str, str]]:
    """(decision, what this model does) for A1-A22; `config` is the model configuration."""
    prep = (data or {}).get("preprocess", {})
    morph = config.has_morphology
    shared = {
        "A2 projections": f"bias-free Linear {config.embed_dim}->{config.proj_dim} for object, gripper{' and morphology' if morph else ''}; AR input {config.proj_dim * (3 if morph else 2)} + 3n; contact logits on the {config.embed_dim}-d embeddings",
        "A3 keypoint 0": f"no AR head for keypoint 0: c_0 is a rank of keypoint 0's contact-map column ({'/'.join(map(str, GEOMATCH_RANKS))} for {len(GEOMATCH_RANKS)} grasps)",
        "A5 hidden layers": f"{config.gcn_layers} graph convolutions after the input one; AR MLPs {config.ar_layers} x {config.ar_hidden} after the input layer",
        "A6 gripper sampling": f"{prep.get('gripper_points', '?')} points, '{prep.get('gripper_sampling', '?')}' sampling"
        if prep
        else "set by the dataset (untrained model)",
        "A7 rest pose": f"'{prep.get('rest_pose', '?')}'"
        + (" (mid-range: paper)" if prep.get("rest_pose") == "mid" else " (quarter: GeoMatch code parity)" if prep.get("rest_pose") == "quarter" else "")
        if prep
        else "set by the dataset (untrained model)",
        "A8 contact logits": f"{config.contact_embedding} · F_G[kp], {'cosine' if config.cosine else 'raw dot product'}, temperature {config.temperature}; L2-normalised GCN outputs{' (F_O, F_G, F_M)' if morph else ''}; mean embedding norm logged per epoch",
        "A14 diversity": "evaluation, not part of the model",
        "A17 model selection": "the last epoch is the reported model"
        + (
            f"; validation carved from the training part ({(data or {}).get('validation', {}).get('by', '?')}, fraction {(data or {}).get('validation', {}).get('fraction', '?')})"
            if data
            else ""
        ),
        "A20 training details": _training_details(training, prep),
        "A21 data count": f"{(data or {}).get('grasps', {}).get('train', '?')} training grasps, {(data or {}).get('grasps', {}).get('validation', '?')} validation grasps"
        if data
        else "untrained",
        "A22 keypoint 0": "keypoint order comes from the hand configurations in the dataset; the paper's keypoint definitions are unknown",
    }
    rows = {**shared, **config.card_decisions(data, training, encoder_init)}
    return [(name, rows.get(name, "n/a")) for name in DECISION_ROWS]


def _training_details(training: dict | None, prep: dict) -> str:
    if not training:
        return "untrained"
    augment = training.get("augment")
    return (
        f"teacher forcing on the ground-truth top contacts (not gated by the 4 cm flag); rotation augmentation "
        f"{'on (σ 0.03, clip 0.1 rad; object side with keypoints and contacts, gripper side with centre/origin features)' if augment else 'off'}; "
        f"grad-value clip {training.get('grad_clip_value')}; kNN k = {prep.get('knn', '?')} plus self, OR-symmetrised"
    )


def deviations(config, training: dict | None) -> list[str]:
    """How this model departs from the paper / the reference code; `config` is the model configuration."""
    out = ["kNN propagation is sparse (CSR over the batch), numerically equal to the reference's dense D^-1(A+I) (unit-tested)"]
    out += config.card_deviations(training)
    if config.mask_inactive:
        out.append("inactive keypoints (> 4 cm) left out of both losses (the reference keeps them as all-negative columns)")
    if config.input_scale != 1.0:
        out.append(f"xyz inputs multiplied by input_scale {config.input_scale} (the reference feeds metres)")
    if config.temperature != 1.0:
        out.append(f"contact logits divided by temperature {config.temperature}")
    if training:
        out.append(
            "validation on a seeded carve of the training part, never on the split's test objects or held-out hands (the reference validated on its test objects)"
        )
        if training.get("augment"):
            out.append("augmentation rotates the teacher-forcing contacts with the object (the reference does not) and is redrawn every epoch")
        if training.get("precision") not in (None, "fp32"):
            out.append(f"mixed precision: {training.get('precision')}")
    return out


def model_card(model, meta: dict) -> str:
    """Markdown card for a checkpoint folder."""
    config, data, training, metrics = meta["config"], meta.get("data"), meta.get("training"), meta.get("metrics")
    title = meta.get("variant") or meta["type"]
    lines = [
        f"# {title}",
        "",
        (
            f"A gmpp `{meta['type']}` model{' (registry variant `' + meta['variant'] + '`)' if meta.get('variant') else ''}: "
            f"{model.num_parameters():,} parameters, {model.num_parameters(trainable_only=True):,} trainable. "
            f"Written by gmpp {meta['gmpp_version']} for dataset schema v{meta['dataset_schema_version']}."
        ),
        "",
        "```python",
        "from gmpp_models import from_pretrained",
        "",
        'model = from_pretrained("THIS_FOLDER")',
        f"contacts = model.predict_contacts(batch, ranks={GEOMATCH_RANKS})",
        "```",
        "",
    ]
    lines += ["## Data", ""]
    if data:
        prep = data.get("preprocess", {})
        lines += [
            f"- dataset: `{data.get('dataset')}` (schema v{data.get('schema_version')}, provenance sha256 `{str(data.get('provenance_sha256'))[:16]}`)",
            f"- split: `{data.get('split')}` ({data.get('split_rule', '')})",
            f"- hands trained on: {_join(data.get('train_hands'))}",
            f"- hands held out: {_join(data.get('held_out_hands'))}",
            f"- objects: {len(data.get('train_objects', []))} train, {len(data.get('test_objects', []))} held out ({_join(data.get('test_objects'))})",
            (
                f"- grasps: {data.get('grasps', {}).get('train')} train, {data.get('grasps', {}).get('validation')} validation "
                f"(carved by {data.get('validation', {}).get('by')}, fraction {data.get('validation', {}).get('fraction')}, seed {data.get('validation', {}).get('seed')})"
            ),
            f"- morphology features: `{data.get('feature_set')}`; S_O = {data.get('object_points')}, S_G = {data.get('gripper_points')}, N = {data.get('num_keypoints')}",
            "",
            "| preprocessing | value |",
            "|---|---|",
        ]
        lines += [f"| {k} | {v} |" for k, v in sorted(prep.items())]
    else:
        lines.append("Untrained (no data recorded).")
    lines += ["", "## Training", ""]
    if training:
        command = training.get("command")
        lines += [f"- command: `{command}`" if command else "- command: not recorded (trained through the Python API)"]
        for key in (
            "epochs",
            "batch_size",
            "lr",
            "betas",
            "grad_clip_value",
            "seed",
            "precision",
            "world_size",
            "threads",
            "augment",
            "mask_inactive",
            "init_encoders",
            "extra_data",
        ):
            if key in training:
                lines.append(f"- {key}: {training[key]}")
        lines.append(
            f"- losses: BCE pos_weight {config['contact_pos_weight']} (contact) / {config['ar_pos_weight']} (AR), weights {config['contact_loss_weight']} / {config['ar_loss_weight']}"
        )
    else:
        lines.append("Not trained.")
    lines += ["", "## Metrics (last epoch)", ""]
    if metrics:
        lines += ["| metric | value |", "|---|---|"] + [f"| {k} | {v:.4g} |" if isinstance(v, float) else f"| {k} | {v} |" for k, v in metrics.items()]
    else:
        lines.append("None recorded.")
    lines += ["", "## Decisions A1-A22 as implemented", "", "| decision | this model |", "|---|---|"]
    lines += [f"| {name} | {text} |" for name, text in decisions(model.config, data, training, meta.get("encoder_init"))]
    lines += ["", "## Deviations from the paper and the reference code", ""] + [f"- {d}" for d in deviations(model.config, training)]
    lines += ["", "## Inputs", "", "| batch entry | shape |", "|---|---|"]
    lines += [f"| {k} | {tuple(v)} |" for k, v in model.config.input_features().items()]
    lines += ["", "## Configuration", "", "```json", json.dumps(config, indent=2), "```", ""]
    return "\n".join(lines)
