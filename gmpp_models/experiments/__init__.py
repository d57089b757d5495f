"""Experiment recipes: the paper's comparisons as one config and one command each.

    report = run_experiment(load_recipe("out_of_domain"), "multidex.h5", Path("runs/ood"), scale="paper", assets=DATA)

recipe.py: a recipe (split, hands, rows, baselines, evaluation settings, scales) and the training runs it makes;
run.py: training them and evaluating the result, and the validation runs that fix a recipe's settings; demo.py: the demo on the embedded default.
"""

from gmpp_models.experiments.recipe import RECIPES, SPLITS, Recipe, Row, list_recipes, load_recipe, training_plan
from gmpp_models.experiments.run import run_experiment, run_validation

__all__ = ["RECIPES", "SPLITS", "Recipe", "Row", "list_recipes", "load_recipe", "run_experiment", "run_validation", "training_plan"]
