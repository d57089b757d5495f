"""Model cards: the README.md of every checkpoint folder, generated from its config.json content.

A card says what the model is (type, variant, parameters, inputs), what it was trained on (dataset,
preprocessing, split, hands held out, objects), how (the command, optimiser, losses, validation carve,
encoder initialisation), how well (last-epoch metrics), and how each of the decisions A1-A22
(shared/reference/geomatchpp-decisions.md) is implemented in *this* model, with the deviations.
"""

from __future__ import annotations

import json


def _join(values) -> str:
    values = list(values or [])
    return ", ".join(str(v) for v in values) if values else "none"


def decisions(config: dict, model_type: str, data: dict | None, training: dict | None, encoder_init: dict | None) -> list[tuple[str, str]]:
    """(decision, what this model does) for A1-A22."""
    pp = model_type == "geomatchpp"
    prep = (data or {}).get("preprocess", {})
    morph = pp and config.get("use_morphology", True)
    n_ = "n/a (GeoMatch has no morphology branch)"
    axis = config.get("attention_axis", "points")
    rows = [
        ("A1 token axis", (f"{'(a) tokens = points / nodes, width ' + str(config['embed_dim']) if axis == 'points' else '(b) tokens = the ' + str(config['embed_dim']) + ' channels, widths S_O=' + str(config.get('object_points')) + ' and S_M=' + str(config.get('max_nodes'))}; "
                           f"{config.get('num_blocks')} encoder + decoder block, {config.get('num_heads')} heads, ff {config.get('ff_dim')}, no dropout, pre-LN + final LN, separate T_O/T_{'M' if morph else 'G'}") if pp else "n/a (GeoMatch has no transformer)"),
        ("A2 projections", f"bias-free Linear {config['embed_dim']}->{config['proj_dim']} for object, gripper{' and morphology' if morph else ''}; AR input {config['proj_dim'] * (3 if morph else 2)} + 3n; contact logits on the {config['embed_dim']}-d embeddings"),
        ("A3 keypoint 0", "no AR head for keypoint 0: c_0 is a rank of keypoint 0's contact-map column (0/20/50/100 for 4 grasps)"),
        ("A4 morphology GCN", f"GraphConv F->{config['gcn_hidden']}, {config['gcn_layers']} x {config['gcn_hidden']}->{config['gcn_hidden']}, Linear ->{config['embed_dim']}, F = {config.get('feature_set')} features" if morph else n_),
        ("A5 hidden layers", f"{config['gcn_layers']} graph convolutions after the input one; AR MLPs {config['ar_layers']} x {config['ar_hidden']} after the input layer"),
        ("A6 gripper sampling", f"{prep.get('gripper_points', '?')} points, '{prep.get('gripper_sampling', '?')}' sampling" if prep else "set by the dataset (untrained model)"),
        ("A7 rest pose", f"'{prep.get('rest_pose', '?')}'" + (" (mid-range: paper)" if prep.get("rest_pose") == "mid" else " (quarter: GeoMatch code parity)" if prep.get("rest_pose") == "quarter" else "") if prep else "set by the dataset (untrained model)"),
        ("A8 contact logits", f"{'F̂_O' if pp else 'F_O'} · F_G[kp], {'cosine' if config['cosine'] else 'raw dot product'}, temperature {config['temperature']}; L2-normalised GCN outputs{' (F_O, F_G, F_M)' if morph else ''}; mean embedding norm logged per epoch"),
        ("A9 padding", (f"padded F_M rows zeroed after the GCN and after T_M; key-padding masks {'on' if config.get('mask_padding') else 'off (paper as written)'}") if morph else n_),
        ("A10-A13 morphology data", "from the dataset (gmpp_data.morphology): root offset zero (A10 a), meshless links centre = link origin and size 0 (A11), OBB of the posed visual meshes (A12); the model row-normalises joint edges + I with a zero-degree guard (A13)" if morph else n_),
        ("A14 diversity", "evaluation, not part of the model"),
        ("A15 encoder source", _encoder_source(encoder_init, config, pp)),
        ("A16 what is frozen", {"frozen": "object and gripper GCNs frozen; morphology GCN, transformers, projections and AR heads trained",
                                "finetune": "object and gripper GCNs initialised from GeoMatch and fine-tuned",
                                "scratch": "every module trained from scratch"}[config["encoders"]] if pp else "n/a (GeoMatch trains everything)"),
        ("A17 model selection", "the last epoch is the reported model" + (f"; validation carved from the training part ({(data or {}).get('validation', {}).get('by', '?')}, fraction {(data or {}).get('validation', {}).get('fraction', '?')})" if data else "")),
        ("A18 point-cloud-only", ("yes: T_G(F_G, F_O) replaces T_M, T_O attends to the gripper points, AR input 128 + 3n" if not morph else "no (morphology used)") if pp else "n/a"),
        ("A19 joint features", "axis URDF-local, limits [lower, upper], zero for fixed joints and the root, attributed to the child link (dataset)" if pp and config.get("feature_set") == "joints" else "not used by this model"),
        ("A20 training details", _training_details(training, prep)),
        ("A21 data count", f"{(data or {}).get('grasps', {}).get('train', '?')} training grasps, {(data or {}).get('grasps', {}).get('validation', '?')} validation grasps" if data else "untrained"),
        ("A22 keypoint 0", "keypoint order comes from the hand configurations in the dataset; the paper's keypoint definitions are unknown"),
    ]
    return rows


def _encoder_source(encoder_init: dict | None, config: dict, pp: bool) -> str:
    if not pp:
        return "this model can supply GeoMatch++'s encoders" + (" (gather bug on: not suitable, A15 wants it fixed)" if config.get("reference_gather_bug") else " (gather fixed)")
    if config["encoders"] == "scratch":
        return "none (scratch)"
    if not encoder_init:
        return "not initialised yet (train with --init-encoders CKPT)"
    return f"{encoder_init.get('path')} ({encoder_init.get('variant')}, same preprocessing and split: checked)"


def _training_details(training: dict | None, prep: dict) -> str:
    if not training:
        return "untrained"
    augment = training.get("augment")
    return (f"teacher forcing on the ground-truth top contacts (not gated by the 4 cm flag); rotation augmentation "
            f"{'on (σ 0.03, clip 0.1 rad; object side with keypoints and contacts, gripper side with centre/origin features)' if augment else 'off'}; "
            f"grad-value clip {training.get('grad_clip_value')}; kNN k = {prep.get('knn', '?')} plus self, OR-symmetrised")


def deviations(config: dict, model_type: str, training: dict | None) -> list[str]:
    """How this model departs from the paper / the reference code."""
    out = ["kNN propagation is sparse (CSR over the batch), numerically equal to the reference's dense D^-1(A+I) (unit-tested)"]
    if model_type == "geomatchpp":
        out.append("attention uses torch's fused scaled_dot_product_attention; LayerNorm is torch's (DCP divides by the unbiased std + eps: a 0.1 % scale difference the gain absorbs)")
        if config.get("mask_padding") and config.get("use_morphology", True):
            out.append("key-padding masks on padded morphology nodes (A9; the paper does not mask)")
        if config.get("attention_axis") == "channels":
            out.append("attention_axis='channels' (A1b reading): outputs depend on point order and on the number of padded nodes")
    if config.get("reference_gather_bug"):
        out.append("reference_gather_bug: AR heads conditioned on gripper node n, not keypoint n (reference parity)")
    if config.get("mask_inactive"):
        out.append("inactive keypoints (> 4 cm) left out of both losses (the reference keeps them as all-negative columns)")
    if config.get("input_scale", 1.0) != 1.0:
        out.append(f"xyz inputs multiplied by input_scale {config['input_scale']} (the reference feeds metres)")
    if config.get("temperature", 1.0) != 1.0:
        out.append(f"contact logits divided by temperature {config['temperature']}")
    if training:
        out.append("validation on a seeded carve of the training part, never on the split's test objects or held-out hands (the reference validated on its test objects)")
        if training.get("augment"):
            out.append("augmentation rotates the teacher-forcing contacts with the object (the reference does not) and is redrawn every epoch")
        if training.get("precision") not in (None, "fp32"):
            out.append(f"mixed precision: {training.get('precision')}")
    return out


def model_card(model, meta: dict) -> str:
    """Markdown card for a checkpoint folder."""
    config, data, training, metrics = meta["config"], meta.get("data"), meta.get("training"), meta.get("metrics")
    title = meta.get("variant") or meta["type"]
    lines = [f"# {title}", "",
             (f"A gmpp `{meta['type']}` model{' (registry variant `' + meta['variant'] + '`)' if meta.get('variant') else ''}: "
              f"{model.num_parameters():,} parameters, {model.num_parameters(trainable_only=True):,} trainable. "
              f"Written by gmpp {meta['gmpp_version']} for dataset schema v{meta['dataset_schema_version']}."), "",
             "```python", "from gmpp_models import from_pretrained", "model = from_pretrained(\"THIS_FOLDER\")",
             "contacts = model.predict_contacts(batch, ranks=(0, 20, 50, 100))", "```", ""]
    lines += ["## Data", ""]
    if data:
        prep = data.get("preprocess", {})
        lines += [f"- dataset: `{data.get('dataset')}` (schema v{data.get('schema_version')}, provenance sha256 `{str(data.get('provenance_sha256'))[:16]}`)",
                  f"- split: `{data.get('split')}` ({data.get('split_rule', '')})",
                  f"- hands trained on: {_join(data.get('train_hands'))}",
                  f"- hands held out: {_join(data.get('held_out_hands'))}",
                  f"- objects: {len(data.get('train_objects', []))} train, {len(data.get('test_objects', []))} held out ({_join(data.get('test_objects'))})",
                  (f"- grasps: {data.get('grasps', {}).get('train')} train, {data.get('grasps', {}).get('validation')} validation "
                   f"(carved by {data.get('validation', {}).get('by')}, fraction {data.get('validation', {}).get('fraction')}, seed {data.get('validation', {}).get('seed')})"),
                  f"- morphology features: `{data.get('feature_set')}`; S_O = {data.get('object_points')}, S_G = {data.get('gripper_points')}, N = {data.get('num_keypoints')}",
                  "", "| preprocessing | value |", "|---|---|"]
        lines += [f"| {k} | {v} |" for k, v in sorted(prep.items())]
    else:
        lines.append("Untrained (no data recorded).")
    lines += ["", "## Training", ""]
    if training:
        command = training.get("command")
        lines += [f"- command: `{command}`" if command else "- command: not recorded (trained through the Python API)"]
        for key in ("epochs", "batch_size", "lr", "betas", "grad_clip_value", "seed", "precision", "world_size", "threads", "augment", "mask_inactive", "init_encoders"):
            if key in training:
                lines.append(f"- {key}: {training[key]}")
        lines.append(f"- losses: BCE pos_weight {config['contact_pos_weight']} (contact) / {config['ar_pos_weight']} (AR), weights {config['contact_loss_weight']} / {config['ar_loss_weight']}")
    else:
        lines.append("Not trained.")
    lines += ["", "## Metrics (last epoch)", ""]
    if metrics:
        lines += ["| metric | value |", "|---|---|"] + [f"| {k} | {v:.4g} |" if isinstance(v, float) else f"| {k} | {v} |" for k, v in metrics.items()]
    else:
        lines.append("None recorded.")
    lines += ["", "## Decisions A1-A22 as implemented", "", "| decision | this model |", "|---|---|"]
    lines += [f"| {name} | {text} |" for name, text in decisions(config, meta["type"], data, training, meta.get("encoder_init"))]
    lines += ["", "## Deviations from the paper and the reference code", ""] + [f"- {d}" for d in deviations(config, meta["type"], training)]
    lines += ["", "## Inputs", "", "| batch entry | shape |", "|---|---|"]
    lines += [f"| {k} | {tuple(v)} |" for k, v in model.config.input_features().items()]
    lines += ["", "## Configuration", "", "```json", json.dumps(config, indent=2), "```", ""]
    return "\n".join(lines)
