"""Annealed optimisation of grasp energies, batched over restarts (DexGraspNet's scheme).

Each step proposes, for every restart at once, an RMSProp-scaled gradient step on q and, with probability
`switch_probability` per contact, a new contact candidate; the proposal is accepted with the Metropolis rule
at a temperature that decays geometrically. Proposals are projected onto the joint limits: with the limit penalty
alone (weight 1 per radian against 100 per metre of contact distance) the contact term pulled Robotiq-3F's
joints up to 0.2 rad past their limits, and the simulator, which enforces them, then held a different grasp.
Restarts start around the object: the hand's approach direction
(palm -> grasp centre) points at the object from a random direction, with random roll, jitter and a slightly
open hand. Everything is seeded.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch
import trimesh
from scipy.spatial.transform import Rotation

from gmpp_data.errors import GmppError
from gmpp_data.geometry.rotation import rot6d_from_matrix
from gmpp_data.objects.sdf import ObjectSDF
from gmpp_data.synthesis.energy import EnergyWeights, HandGeometry, grasp_energy


@dataclass(frozen=True)
class SynthesisConfig:
    """Args:
    restarts: grasps optimised together (one batch).
    iterations: annealing steps.
    contacts: contact points per grasp.
    step_size, final_step_size: RMSProp step (m or rad per step), decayed geometrically from the first to the
        second over the run.
    temperature, final_temperature: Metropolis temperature, decayed geometrically over the run (DexGraspNet
        starts at 18 and runs 6000 steps; the same range over fewer steps is a faster schedule).
    switch_probability: chance per contact and step to propose another candidate.
    standoff: range of the palm's initial distance beyond the object's hull, as a multiple of the hand's
        palm-to-grasp-centre length.
    jitter_deg: random tilt of the initial approach (degrees).
    open_fraction: initial joints at lower + U(open_fraction) * range.
    weights: energy weights.
    seed: seeds initial poses and the annealing.
    """

    restarts: int = 32
    iterations: int = 400
    contacts: int = 4
    step_size: float = 0.005
    final_step_size: float = 0.001
    temperature: float = 18.0
    final_temperature: float = 0.01
    switch_probability: float = 0.5
    standoff: tuple[float, float] = (0.3, 0.8)
    jitter_deg: float = 25.0
    open_fraction: tuple[float, float] = (0.1, 0.5)
    weights: EnergyWeights = field(default_factory=EnergyWeights)
    seed: int = 0

    def __post_init__(self):
        if self.restarts < 1 or self.iterations < 1 or self.contacts < 1:
            raise GmppError("synthesis config: restarts, iterations and contacts must be positive")
        if not 0 < self.final_step_size <= self.step_size < 1 or not 0 < self.final_temperature <= self.temperature:
            raise GmppError("synthesis config: need 0 < final_step_size <= step_size < 1 and 0 < final_temperature <= temperature")
        if not 0 <= self.switch_probability <= 1:
            raise GmppError(f"synthesis config: switch_probability {self.switch_probability} not in [0, 1]")
        if len(self.open_fraction) != 2 or not 0 <= self.open_fraction[0] <= self.open_fraction[1] <= 1:
            raise GmppError(f"synthesis config: open_fraction {tuple(self.open_fraction)} must be two numbers with 0 <= low <= high <= 1")


def _hull_points(mesh: trimesh.Trimesh, directions: np.ndarray, centre: np.ndarray) -> np.ndarray:
    """Where rays from `centre` along `directions` (B, 3) leave the object's convex hull."""
    hull = mesh.convex_hull
    normals, offsets = hull.face_normals, np.einsum("ij,ij->i", hull.face_normals, hull.triangles[:, 0])
    along = directions @ normals.T  # (B, F)
    reach = np.where(along > 1e-9, (offsets - normals @ centre)[None] / np.maximum(along, 1e-9), np.inf)
    return centre + directions * reach.min(axis=1, keepdims=True)


def initial_poses(geometry: HandGeometry, mesh: trimesh.Trimesh, config: SynthesisConfig, rng: np.random.Generator) -> np.ndarray:
    """(restarts, 9 + DoF) starting poses around the object."""
    count = config.restarts
    centre = mesh.centroid
    directions = rng.normal(size=(count, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    surface = _hull_points(mesh, directions, centre)
    # rotate the hand's approach direction onto -direction, then roll about it and tilt a little
    align = [Rotation.align_vectors([-d], [geometry.approach])[0] for d in directions]
    roll = Rotation.from_rotvec(directions * rng.uniform(0, 2 * np.pi, (count, 1)))
    tilt = Rotation.from_rotvec(rng.normal(size=(count, 3)) * np.radians(config.jitter_deg) / np.sqrt(3))
    rotation = np.stack([(tilt[i] * roll[i] * align[i]).as_matrix() for i in range(count)])
    lower, upper = geometry.lower.numpy().astype(np.float64), geometry.upper.numpy().astype(np.float64)
    q = np.zeros((count, 9 + len(lower)))
    q[:, 3:9] = rot6d_from_matrix(torch.as_tensor(rotation)).numpy()
    q[:, 9:] = lower + rng.uniform(*config.open_fraction, (count, len(lower))) * (upper - lower)
    palm_target = surface + directions * rng.uniform(*config.standoff, (count, 1)) * geometry.palm_to_centre
    q[:, :3] = palm_target - np.einsum("bij,j->bi", rotation, geometry.palm_point)
    return q


@dataclass
class OptimisationResult:
    """q (B, 9 + DoF), contacts (B, n) candidate indices, energies {term: (B,)}, and the accepted-step rate."""

    q: np.ndarray
    contacts: np.ndarray
    energies: dict[str, np.ndarray]
    acceptance: float


def optimise(
    geometry: HandGeometry, sdf: ObjectSDF, mesh: trimesh.Trimesh, config: SynthesisConfig, seed: int | None = None, on_step=None
) -> OptimisationResult:
    """Anneal `config.restarts` grasps of one object."""
    seed = config.seed if seed is None else seed
    rng = np.random.default_rng(seed)
    generator = torch.Generator().manual_seed(int(rng.integers(2**31)))
    q = torch.as_tensor(initial_poses(geometry, mesh, config, rng), dtype=torch.float32)
    candidates = len(geometry.candidate_local)
    contacts = torch.randint(candidates, (config.restarts, config.contacts), generator=generator)
    centre = torch.tensor(mesh.centroid, dtype=torch.float32)

    def energy_and_gradient(q_value, contact_value):
        q_value = q_value.detach().requires_grad_(True)
        terms = grasp_energy(geometry, sdf, q_value, contact_value, config.weights, centre)
        (gradient,) = torch.autograd.grad(terms["total"].sum(), q_value)
        return {k: v.detach() for k, v in terms.items()}, gradient

    energy, gradient = energy_and_gradient(q, contacts)
    square = torch.zeros_like(q)
    accepted = 0
    for step in range(config.iterations):
        progress = step / max(1, config.iterations - 1)
        step_size = config.step_size * (config.final_step_size / config.step_size) ** progress
        temperature = config.temperature * (config.final_temperature / config.temperature) ** progress
        square = 0.98 * square + 0.02 * gradient**2
        proposal = q - step_size * gradient / (square.sqrt() + 1e-6)
        proposal = torch.cat([proposal[:, :9], torch.clamp(proposal[:, 9:], geometry.lower, geometry.upper)], dim=1)
        switch = torch.rand(contacts.shape, generator=generator) < config.switch_probability
        proposed_contacts = torch.where(switch, torch.randint(candidates, contacts.shape, generator=generator), contacts)
        new_energy, new_gradient = energy_and_gradient(proposal, proposed_contacts)
        accept = torch.rand(config.restarts, generator=generator) < torch.exp((energy["total"] - new_energy["total"]) / temperature)
        accepted += int(accept.sum())
        q = torch.where(accept[:, None], proposal, q)
        contacts = torch.where(accept[:, None], proposed_contacts, contacts)
        gradient = torch.where(accept[:, None], new_gradient, gradient)
        energy = {k: torch.where(accept, new_energy[k], energy[k]) for k in energy}
        if on_step:
            on_step(step)
    return OptimisationResult(
        q.numpy().astype(np.float64), contacts.numpy(), {k: v.numpy() for k, v in energy.items()}, accepted / (config.iterations * config.restarts)
    )
