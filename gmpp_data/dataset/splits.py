"""Named splits stored in the dataset: the GenDexGrasp/GeoMatch object split and leave-one-hand-out splits.

- ``objects``: GenDexGrasp's 10 unseen objects (those present) are the test objects, all others train, every
  hand in both. Without any of them (e.g. the embedded default's primitives) a seeded 20 % of the objects
  (at least one) is held out instead; the rule used is stored as an attribute.
- ``holdout_<hand>``: the same objects, trained on every other hand and evaluated on `<hand>` (the paper's
  out-of-domain protocol: train on 4 hands, test the held-out one).
- ``val_holdout_<hand>``: the validation protocol that chooses an experiment's settings before its test run.
  It never reads a test object: a seeded 20 % of the *training* objects (at least one) are its validation
  objects, it trains on every other hand and the remaining training objects, and it is evaluated on `<hand>`
  and the validation objects. A recipe then holds out only hands that its test table does not report.
"""

from __future__ import annotations

import numpy as np

GENDEXGRASP_UNSEEN_OBJECTS = (
    "contactdb+apple",
    "contactdb+camera",
    "contactdb+cylinder_medium",
    "contactdb+door_knob",
    "contactdb+rubber_duck",
    "contactdb+water_bottle",
    "ycb+baseball",
    "ycb+pear",
    "ycb+potted_meat_can",
    "ycb+tomato_soup_can",
)


def object_split(objects: list[str], seed: int, test_fraction: float = 0.2) -> tuple[list[str], list[str], str]:
    """(train objects, test objects, rule) for the given object names."""
    objects = sorted(objects)
    unseen = [name for name in objects if name in GENDEXGRASP_UNSEEN_OBJECTS]
    if unseen:
        return [o for o in objects if o not in unseen], unseen, "gendexgrasp: the 10 unseen objects of GenDexGrasp/GeoMatch"
    if len(objects) < 2:
        return objects, [], "single object: no test objects"
    count = max(1, int(round(test_fraction * len(objects))))
    test = sorted(np.random.default_rng(seed).choice(objects, size=count, replace=False).tolist())
    return [o for o in objects if o not in test], test, f"seeded: {count} of {len(objects)} objects held out (seed {seed})"


def validation_objects(train_objects: list[str], seed: int, fraction: float = 0.2) -> list[str]:
    """A seeded `fraction` of the training objects (at least one, leaving at least one): the validation objects."""
    train_objects = sorted(train_objects)
    if len(train_objects) < 2:
        return []
    count = min(len(train_objects) - 1, max(1, int(round(fraction * len(train_objects)))))
    return sorted(np.random.default_rng([seed, 1]).choice(train_objects, size=count, replace=False).tolist())


def build_splits(objects: list[str], hands: list[str], seed: int) -> dict[str, dict]:
    """Every named split: {name: {kind, rule, train_objects, test_objects, train_hands, test_hands}}."""
    train, test, rule = object_split(objects, seed)
    hands = sorted(hands)
    splits = {"objects": {"kind": "objects", "rule": rule, "train_objects": train, "test_objects": test, "train_hands": hands, "test_hands": hands}}
    if len(hands) > 1:
        validate = validation_objects(train, seed)
        fit = [o for o in train if o not in validate]
        for hand in hands:
            splits[f"holdout_{hand}"] = _holdout("holdout_hand", f"{rule}; hand {hand} held out", train, test, hands, hand)
            if validate:
                rule_v = f"validation: {len(validate)} of the {len(train)} training objects (seed {seed}); hand {hand} held out; no test object"
                splits[f"val_holdout_{hand}"] = _holdout("validation_holdout_hand", rule_v, fit, validate, hands, hand)
    return splits


def _holdout(kind: str, rule: str, train: list[str], test: list[str], hands: list[str], hand: str) -> dict:
    return {"kind": kind, "rule": rule, "train_objects": train, "test_objects": test, "train_hands": [h for h in hands if h != hand], "test_hands": [hand]}
