"""The blind policy shipped in ``wildwalk/pretrained/`` walks in the simulated court: what a new user watches first.

This is the project's learning result in test form: a policy trained with ``wildwalk train`` (provenance.json says
which run and how it evaluated) is evaluated with ``wildwalk eval``'s own code on the real MuJoCo court, on a seed
it was neither trained nor selected on. A policy that stands (e.g. weights that failed to load, or a broken action
path) walks 0 m and fails; one that only lunges and falls covers little distance and fails too.
"""

from __future__ import annotations

import json

import wildwalk.pretrained as pretrained
from wildwalk.eval.evaluate import evaluate

NAME = "blind-walk"


def test_a_walking_blind_policy_is_shipped_with_its_provenance():
    assert NAME in pretrained.names()
    provenance = json.loads((pretrained.source(NAME) / "provenance.json").read_text())
    assert provenance["evaluation"]["forward_speed_mean"] >= 0.1  # the bar a shipped walker must clear (it recorded 0.276 m/s)
    assert provenance["evaluation"]["falls_per_minute"] <= 1.0


def test_the_shipped_blind_policy_walks_in_the_simulated_court(tmp_path):
    run_dir = pretrained.materialise(NAME, tmp_path / "run")
    summary = evaluate(run_dir, "nominal", episodes=2, seed=2468)
    # Measured for the shipped policy: 0.31 m/s and 18.5 m on this seed, 0.29-0.34 m/s and 8-19 m on others;
    # standing still gives 0 and 0, a lunge-and-fall policy a fraction of a metre.
    assert summary["forward_speed_mean"] > 0.1  # m/s, true speed along the true heading over all steps
    assert summary["distance_mean"] > 4.0  # m of path per 50 s episode
    # A walker that lunges and falls can cover distance too; the shipped one must stay up as its provenance says
    # (at most one fall a minute, so at most one in these two 50 s episodes).
    assert summary["falls"] <= 1, summary
    assert summary["falls_per_minute"] <= 1.0, summary
