"""Lockstep collection (``train.lockstep``): actors and the learner take turns, so that a seed is one run.

Why: with free-running actor threads (even with ``replay.actors_wait``) which episode enters replay first, which
weights each episode starts with and what each batch can draw all depend on how the machine schedules the threads;
two runs of one seed compute the same functions of different inputs and soon differ completely. A lever compared
on one seed then compares two draws. In lockstep the run advances in *rounds*: every actor runs one episode with
the weights of the round's start, the round's episodes enter replay in actor order, the learner takes every SGD step
they entitle it to, periodic evaluations take a copy of the weights at that point, and only then does the next
round start. Everything a run computes is then a function of its config and seed (tested: two runs give the same
episode files and the same checkpoint). The price is that collection and learning no longer overlap, and a short
episode waits for the round's longest; a real robot never waits, so this is for simulation only.

A resumed lockstep run is just as reproducible from its run directory, but not equal to the run that never
stopped: the checkpoint it resumes from precedes the last episodes on disk, whose SGD steps are taken again.
"""

from __future__ import annotations

import threading
from typing import Any

from wildwalk.types import Episode


class Rounds:
    """The turn-taking between the actor threads and the learner thread (the only shared state is here)."""

    def __init__(self, actors: int):
        self.actors = int(actors)
        self._cond = threading.Condition()
        self._opened = 0  # rounds the learner has started
        self._episodes: dict[int, Episode] = {}  # actor index -> its episode of the open round
        self._open = False

    # ---------------------------------------------------------------- actor side
    def wait_turn(self, done: int, timeout: float) -> bool:
        """Block an actor that has run ``done`` episodes until round ``done`` is open (False on timeout)."""
        with self._cond:
            return self._cond.wait_for(lambda: self._opened > done, timeout)

    def hand_in(self, index: int, episode: Episode) -> None:
        with self._cond:
            if index in self._episodes:
                raise RuntimeError(f"actor {index} handed in two episodes in one round")
            self._episodes[index] = episode
            self._cond.notify_all()

    # ---------------------------------------------------------------- learner side
    @property
    def open(self) -> bool:
        """A round is under way: its episodes are not all in yet, or not yet taken."""
        return self._open

    def open_next(self) -> None:
        with self._cond:
            if self._open:
                raise RuntimeError("a round is already open")
            self._open = True
            self._opened += 1
            self._cond.notify_all()

    def take(self, timeout: float) -> list[Episode] | None:
        """The open round's episodes in actor order, once every actor has handed one in (None on timeout)."""
        with self._cond:
            if not self._cond.wait_for(lambda: len(self._episodes) == self.actors, timeout):
                return None
            episodes = [self._episodes[i] for i in sorted(self._episodes)]
            self._episodes.clear()
            self._open = False
            return episodes

    def drain(self) -> list[Episode]:
        """Whatever was handed in and not taken (a run stopping mid-round), in actor order: still to be stored."""
        with self._cond:
            episodes = [self._episodes[i] for i in sorted(self._episodes)]
            self._episodes.clear()
            return episodes


class FrozenWeights:
    """A weights source that answers one copy of the weights until given another: the evaluator's in lockstep,
    so that what it evaluates is the policy at a round boundary, not whatever the learner holds when it looks."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._weights: tuple[int, Any] | None = None

    def set(self, weights: tuple[int, Any]) -> None:
        with self._lock:
            self._weights = weights

    def get_weights(self) -> tuple[int, Any]:
        with self._lock:
            if self._weights is None:
                raise RuntimeError("no weights frozen yet")
            return self._weights
