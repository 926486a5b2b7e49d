"""The learner benchmark's FLOP accounting: what ``wildwalk bench`` divides by to say how close the learner is to
compute-bound must count the work a step really does."""

from __future__ import annotations

import numpy as np

from wildwalk.agents.dmpo import DMPOAgent
from wildwalk.agents.dmpo.bench import matmul_gflop_per_s, step_flops

from tests.agents.test_dmpo_learner import ACTIONS, BLIND, SMALL, make_batch


def test_step_flops_count_the_e_steps_sampled_critic_passes():
    """Each action sampled per state adds one target-critic pass over the batch: at least its two matrix products
    behind the first layer (hidden x hidden, hidden x atoms) per row, 2 FLOPs per multiply-add."""
    batch = make_batch(BLIND, b=8)
    few = step_flops(DMPOAgent(SMALL.replace(num_samples=2), BLIND, ACTIONS, seed=0), batch)
    many = step_flops(DMPOAgent(SMALL.replace(num_samples=10), BLIND, ACTIONS, seed=0), batch)
    h, atoms = SMALL.critic_hidden[-1], SMALL.num_atoms
    assert np.isfinite(few) and few > 0
    assert many - few >= 2 * 8 * (10 - 2) * (h * h + h * atoms)


def test_matmul_rate_is_a_positive_finite_rate():
    rate = matmul_gflop_per_s(rows=64, width=64, seconds=0.2)
    assert np.isfinite(rate) and rate > 0
