"""Grasp synthesis for any URDF hand: batched energy optimisation in torch (DexGraspNet-style annealing over
contact distance, force closure, penetration, self-penetration and joint limits), then a physics filter.

    from gmpp_data.synthesis import SynthesisConfig, synthesize_object
"""

from gmpp_data.synthesis.energy import EnergyWeights, HandGeometry, grasp_energy, hand_geometry
from gmpp_data.synthesis.optimizer import SynthesisConfig, initial_poses, optimise

__all__ = ["EnergyWeights", "HandGeometry", "SynthesisConfig", "grasp_energy", "hand_geometry", "initial_poses", "optimise"]
