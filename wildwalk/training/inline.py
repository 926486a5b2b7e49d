"""The one-machine runner: actor threads and the learner in one process, no outside services.

Roles, as in Acme, talk only through narrow interfaces:

* **actors** (:class:`wildwalk.actor.Actor`, one thread each) fetch weights at each episode start from a
  :class:`LearnerWeights` source and hand whole episodes to :meth:`InlineRunner._collect`, which writes the
  episode to ``RUN/episodes/`` (durable, atomic) *before* it enters replay and is counted;
* **replay** (:class:`~wildwalk.replay.ReplayBuffer`) samples n-step batches;
* the **rate limiter** lets the learner (this process's main thread) take a gradient step only while
  ``sgd_steps < ratio × env_steps``; actors never wait unless ``replay.actors_wait`` (simulation) is set;
* with ``train.lockstep`` actors and learner take turns in rounds (:mod:`wildwalk.training.lockstep`): the learner
  thread then takes the actors' episodes into replay itself, in actor order, so that a seed is one run.

The learner checkpoints every ``checkpoint_interval_s``, each ``checkpoint_every_steps`` env steps (if set) and at
exit (also on Ctrl-C / SIGTERM). ``resume=True``
rebuilds replay and the env-step count from ``episodes/`` (every episode ever collected — including those after
the last checkpoint) and the learner and its SGD-step count from the newest checkpoint.

With ``replay.prior_episodes`` the episodes of earlier runs fill a second replay that every batch mixes in
(:mod:`wildwalk.training.prior_data`), reloaded from their directories on every start and resume; with
``train.init_from`` a new run's learner starts from another run's checkpoint (:mod:`wildwalk.training.init_from`).
"""

from __future__ import annotations

import dataclasses
import json
import queue
import signal
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

from wildwalk.actor import Actor
from wildwalk.config import RunConfig, action_reach_stages, evaluation_config, fall_penalty_stages, scheduled
from wildwalk.builders import (EVAL_ACTOR_INDEX, actor_seed, build_agent, build_env, build_exploration,
                               build_training_env)
from wildwalk.errors import WildwalkError
from wildwalk.health.monitor import HealthMonitor, warning_message
from wildwalk.replay import EpisodeStore, RateLimiter, ReplayBuffer
from wildwalk.replay.mixed import MixedSampler
from wildwalk.training.action_reach import limit_reach
from wildwalk.training.checkpoint import CheckpointDir
from wildwalk.training.evaluation import episode_row
from wildwalk.training.lockstep import FrozenWeights, Rounds
from wildwalk.training.metrics import MetricsLogger, read_metrics
from wildwalk.training.progress import TrainingProgress
from wildwalk.types import Episode

CHECKPOINT_FORMAT = 1


@dataclasses.dataclass(frozen=True)
class RunPaths:
    """The run directory layout that users' scripts rely on (README: config.json, metrics.jsonl, checkpoints/,
    episodes/)."""

    root: Path

    @property
    def config(self) -> Path:
        return self.root / "config.json"

    @property
    def metrics(self) -> Path:
        return self.root / "metrics.jsonl"

    @property
    def checkpoints(self) -> Path:
        return self.root / "checkpoints"

    @property
    def episodes(self) -> Path:
        return self.root / "episodes"

    @property
    def prior(self) -> Path:
        """What prior data and initial networks each start of the run used (wildwalk.training.prior_data)."""
        return self.root / "prior.json"


# What InlineRunner._next_evaluation answers when no evaluation is due now, or none will be.
_EVAL_WAIT, _EVAL_DONE = "wait", "done"

# A second stop signal this soon after the first is the same request delivered twice (see _defer_stop_signals).
DUPLICATE_SIGNAL_S = 2.0

def load_learner_state(learner, state: dict, path: Path) -> None:
    """Restore the learner from a checkpoint, or say clearly which file does not fit these networks."""
    try:
        learner.load_state_dict(state["learner"])
    except (ValueError, KeyError, TypeError) as exc:
        raise WildwalkError(f"checkpoint {path} does not match this run's networks "
                            f"(config.json or the code changed?): {exc}") from exc


class RunnerClosed(WildwalkError):
    """The runner is finishing and takes no more episodes (see :meth:`InlineRunner.insert_episode`)."""


class LearnerWeights:
    """The actors' weights source: the learner's latest actor-side parameters, read under the learner's lock
    (a learner step donates its old buffers, so weights must never be read mid-step)."""

    def __init__(self, learner, lock: threading.Lock):
        self._learner, self._lock = learner, lock

    def get_weights(self) -> tuple[int, Any]:
        with self._lock:
            return self._learner.get_weights()


class InlineRunner:
    def __init__(self, config: RunConfig, run_dir: str | Path, resume: bool = False, quiet: bool = False,
                 local_actors: int | None = None):
        from wildwalk.training import prior_data

        if config.train.lockstep and local_actors == 0:  # refused before the run directory is touched
            raise WildwalkError("train.lockstep takes turns with the inline runner's own actor threads; Ray actors "
                                "and gateway robots never wait for a round: drop the setting or use --runner inline")
        self.config = config = prior_data.absolute_paths(config)
        self.paths = RunPaths(Path(run_dir))
        self.resume = resume
        self.quiet = quiet
        self._prepare_run_dir()

        t, r, d = config.train, config.replay, config.dmpo
        self.store = EpisodeStore(self.paths.episodes, compress=r.compress_episodes)
        self.replay = ReplayBuffer(r.capacity_steps, n_step=d.n_step, discount=d.discount, seed=t.seed)
        # Each actor builds its own env in its own thread (a renderer's GL context belongs to the thread that made
        # it); this probe only tells the agent the spaces.
        probe = build_env(config, seed=t.seed)
        self.agent = build_agent(config, probe)
        probe.close()
        self._learner_lock = threading.Lock()
        self.weights = LearnerWeights(self.agent.learner, self._learner_lock)
        self.checkpoints = CheckpointDir(self.paths.checkpoints, keep=config.train.keep_checkpoints)

        env_steps, sgd_steps, self._episodes, self._time_offset, self._experiment_offset = self._restore()
        # Prior episodes of earlier runs: a second, read-only replay mixed into every batch; never given this run's.
        self.prior = self._load_prior()
        self.sampler = self.replay if self.prior is None else MixedSampler(self.replay, self.prior, r.prior_fraction)
        self._fall_penalty_stages = fall_penalty_stages(t.fall_penalty_ramp)
        self._reach_stages = action_reach_stages(t.action_reach_ramp)
        self.limiter = RateLimiter(r.sgd_per_env_step, r.min_replay_steps, r.actors_wait, env_steps, sgd_steps)
        self.metrics = MetricsLogger(self.paths.root)
        self.health = HealthMonitor()  # live joint health per robot: warning rows as a joint crosses its threshold
        self.progress: TrainingProgress | None = None
        self._start = time.monotonic()
        self._collect_done = threading.Event()  # target reached: actors stop between episodes
        self._abort = threading.Event()  # interrupted: actors truncate the current episode and stop
        self._errors: list[BaseException] = []
        # Hook for the distributed runners (wildwalk.distributed): how many actor threads run here (0: episodes
        # come only through insert_episode, from the gateway or Ray actors), and a stop request from another thread.
        self.local_actors = t.actors if local_actors is None else int(local_actors)
        self._stop_requested = threading.Event()
        # train.lockstep: rounds of one episode per actor, then the learner's steps (wildwalk.training.lockstep);
        # the evaluator then gets copies of the weights at round boundaries through _eval_requests.
        self.rounds = Rounds(self.local_actors) if t.lockstep else None
        self._eval_requests: queue.Queue = queue.Queue()
        self._eval_requests_closed = threading.Event()
        self._intake = threading.Condition()  # insert_episode calls in flight, and whether new ones are refused
        self._intake_busy, self._intake_closed = 0, False
        eval_every = t.eval_every_steps
        self._next_eval = (env_steps // eval_every + 1) * eval_every if eval_every else None
        self._eval_lock = threading.Lock()
        self._count_lock = threading.Lock()

    # ------------------------------------------------------------------ set-up
    def _prepare_run_dir(self) -> None:
        """Check the run directory, then write config.json — only once every check passed, so that a refused
        resume leaves the run as it was."""
        from wildwalk.training.checkpoint import check_resume_config

        root = self.paths.root
        try:
            if self.resume:
                if not self.paths.config.exists():
                    raise WildwalkError(f"--resume: {self.paths.config} does not exist (no run to resume in {root})")
                check_resume_config(RunConfig.load(self.paths.config), self.config, self.paths.config)
            elif self.paths.episodes.exists() and any(self.paths.episodes.iterdir()):
                raise WildwalkError(
                    f"{root} already holds a run ({self.paths.episodes} is not empty): pass --resume to continue it "
                    "or choose another --run-dir"
                )
            from wildwalk.training.prior_data import find_sources

            find_sources(self.config, self.paths.episodes, self.resume)  # missing prior data: refused before writing
            root.mkdir(parents=True, exist_ok=True)
            self.config.save(self.paths.config)
        except OSError as exc:  # read-only or unwritable run directory, a full disk
            raise WildwalkError(f"run directory {root}: {exc.strerror or exc} ({exc.filename or root})") from exc

    def _restore(self) -> tuple[int, int, int, float, float]:
        """(env steps, sgd steps, episodes, elapsed seconds, experiment seconds) for a fresh or a resumed run."""
        self._initialised_from = None  # train.init_from's checkpoint, when this start used it
        self._relabelled_on_resume = 0  # resumed episodes whose rewards the run's task now pays otherwise
        self._checkpoint_prior_rng = None
        if not self.resume:
            self._init_networks()
            return 0, 0, 0, 0.0, 0.0
        # Temp files of writes a crash interrupted hold nothing acknowledged (a write counts once renamed) and
        # would otherwise stay, filling the disk a full disk may have been the reason for the crash.
        from wildwalk.replay.durable import TMP_PREFIX

        for directory in (self.paths.root, self.paths.episodes, self.paths.checkpoints):
            for stale in directory.glob(f"{TMP_PREFIX}*"):
                stale.unlink(missing_ok=True)
        # Count every training episode on disk; load into replay only the newest ones that fit in memory.
        env_steps = episodes = 0
        fits, full, to_load = 0, False, []
        for path, length, info in reversed(list(self.store.headers())):  # skips (and names) damaged files
            if info.get("eval", False):
                continue
            env_steps += length
            episodes += 1
            if full or info.get("invalid", False):
                continue
            if to_load and fits + length + 1 > self.replay.capacity:
                full = True  # older episodes would have been evicted: keep replay a contiguous recent window
                continue
            fits += length + 1
            to_load.append(path)
        import logging
        import warnings

        from wildwalk.distributed.validation import EpisodeRejected, EpisodeSpec
        from wildwalk.replay import CorruptEpisodeWarning
        from wildwalk.training.checkpoint import NoCheckpointWarning

        log = logging.getLogger(__name__)
        # What goes into replay is checked as if it came from outside: a file written by an older version or
        # placed by hand must not put a wrong-shaped or non-finite step into a gradient.
        spec = EpisodeSpec.for_run(self.config, self.agent.observation_space, self.agent.action_space)
        refused: list[str] = []
        for path in reversed(to_load):
            episode = self.store.load(path)
            if episode is None:
                continue
            try:
                spec.check(episode)
            except EpisodeRejected as exc:
                refused.append(f"{path.name}: {exc}")
                message = f"not replaying episode file {path}: {exc}"
                log.warning(message)
                warnings.warn(message, CorruptEpisodeWarning, stacklevel=2)
                continue
            self.replay.insert(self._paid_as_now(episode))
        if refused and len(refused) == len(to_load):
            raise WildwalkError(f"--resume: none of the {len(to_load)} episode files loaded fits this run "
                                f"(config.json or the code changed?); first: {refused[0]}")
        sgd_steps = 0
        found = self.checkpoints.load_latest()
        if found is None and self.checkpoints.paths():
            names = ", ".join(p.name for p in self.checkpoints.paths())
            raise WildwalkError(f"--resume: every checkpoint in {self.paths.checkpoints} is unreadable ({names}); "
                                "the learner's state is lost. Move them aside to resume with a fresh learner")
        if found is not None:
            state, path = found
            load_learner_state(self.agent.learner, state, path)
            sgd_steps = int(state["counters"]["sgd_steps"])
            self.replay.set_rng_state(json.loads(state["replay_rng"]))
            self._checkpoint_prior_rng = state.get("prior_replay_rng")
        else:
            self._init_networks()  # no checkpoint of its own yet: a fine-tuning run starts again from its source
        if found is None and env_steps:
            # Stopped before its first checkpoint: the learner starts afresh. The SGD steps the lost learner was
            # owed are not owed to the new one — taken at once, on a replay that does not change until they are,
            # they would overfit it (actors wait meanwhile when replay.actors_wait is set).
            r = self.config.replay
            sgd_steps = RateLimiter(r.sgd_per_env_step, r.min_replay_steps, env_steps=env_steps).allowed_sgd_steps()
            message = (f"--resume: no checkpoint in {self.paths.checkpoints}: a fresh learner continues on "
                       f"{env_steps:,} env steps of replay, starting its SGD count at {sgd_steps:,}")
            log.warning(message)
            warnings.warn(message, NoCheckpointWarning, stacklevel=2)
        rows = read_metrics(self.paths.metrics)
        elapsed = max((row.get("time", 0.0) or 0.0 for row in rows), default=0.0)
        # Each process's envs start their experiment clock at 0: carry the earlier segments' experiment time on.
        experiment = max((row.get("experiment_time") or 0.0 for row in rows), default=0.0)
        return env_steps, sgd_steps, episodes, float(elapsed), float(experiment)

    def _init_networks(self) -> None:
        """``train.init_from``: the learner starts from that run's checkpoint (a new run, or one resumed before
        its first checkpoint)."""
        if self.config.train.init_from is None:
            return
        from wildwalk.training.init_from import init_learner

        self._initialised_from = init_learner(self.agent.learner, self.config.train.init_from)

    def _load_prior(self) -> ReplayBuffer | None:
        """The prior replay (``replay.prior_episodes``), recorded with the initial networks in ``RUN/prior.json``."""
        from wildwalk.training import prior_data

        loaded = prior_data.load_prior(self.config, self.agent.observation_space, self.agent.action_space,
                                       self.paths.episodes, resume=self.resume)
        if loaded is None and self._initialised_from is None:
            return None
        entry = dict(loaded.provenance) if loaded is not None else {"time": time.strftime("%Y-%m-%d %H:%M:%S"),
                                                                      "resume": self.resume, "sources": []}
        entry["init_from"] = self._initialised_from
        prior_data.record(self.paths.root, entry)
        if loaded is None:
            return None
        if self._checkpoint_prior_rng is not None:
            loaded.replay.set_rng_state(json.loads(self._checkpoint_prior_rng))
        return loaded.replay

    # ------------------------------------------------------------------ helpers
    def elapsed(self) -> float:
        """Seconds of training, continued across resumes (the ``time`` field of metrics rows)."""
        return self._time_offset + time.monotonic() - self._start

    def checkpoint(self) -> Path:
        with self._learner_lock:
            state = {
                "format": CHECKPOINT_FORMAT,
                "learner": self.agent.learner.state_dict(),
                "counters": {
                    "env_steps": self.limiter.env_steps,
                    "sgd_steps": self.limiter.sgd_steps,
                    "episodes": self._episodes,
                },
                "replay_rng": json.dumps(self.replay.rng_state()),
                "time": self.elapsed(),
            }
            if self.prior is not None:
                state["prior_replay_rng"] = json.dumps(self.prior.rng_state())
            return self.checkpoints.save(state, step=self.limiter.sgd_steps)

    # ------------------------------------------------------------------ actor side
    def insert_episode(self, episode: Episode) -> None:
        """An episode collected outside this process (gateway, Ray actor): on disk, then replay and counters.

        Raises :class:`RunnerClosed` — before anything is written — once :meth:`run` is finishing, so a caller
        knows the episode was not taken (a robot keeps it and sends it to the resumed run).
        Raises :class:`~wildwalk.distributed.validation.EpisodeRejected` (nothing written) for an episode that
        does not fit this run. Never an evaluation episode: only this host's own evaluator makes those, so a
        sender's ``info.eval`` is ignored (and recorded as ``claimed_eval``)."""
        from wildwalk.distributed.validation import EpisodeSpec

        spec = EpisodeSpec.for_run(self.config, self.agent.observation_space, self.agent.action_space)
        spec.check(episode)
        if episode.info.pop("eval", False):
            episode.info["claimed_eval"] = True
        with self._intake:
            if self._intake_closed:
                raise RunnerClosed("the learner has stopped taking episodes (run finishing)")
            self._intake_busy += 1
        try:
            self._collect(episode)
        finally:
            with self._intake:
                self._intake_busy -= 1
                self._intake.notify_all()

    def _close_intake(self, timeout: float = 60.0) -> None:
        """Refuse new insert_episode calls and wait for those in flight, before the last checkpoint and logs."""
        with self._intake:
            self._intake_closed = True
            self._intake.wait_for(lambda: self._intake_busy == 0, timeout)

    def stop(self) -> None:
        """Ask a running :meth:`run` (in another thread) to stop as if interrupted: checkpoint, then return."""
        self._stop_requested.set()

    def _collect(self, episode: Episode, evaluation: bool = False, counters: tuple[int, int] | None = None) -> None:
        """An episode's way in: disk first (nothing lost), then replay and the counters, then the logs.

        Everything that reads the episode's content (its metrics row) happens before the write: a failure there
        then leaves no file behind, and a sender's retry cannot store a copy per try. ``counters``: the (env, SGD)
        steps an evaluation's weights were taken at (lockstep), else the counts as the episode arrives."""
        episode.info["eval"] = evaluation
        row = {**episode_row(episode), "time": self.elapsed(), "eval": evaluation}
        if row.get("experiment_time") is not None:  # continued across resumes, like "time"
            row["experiment_time"] += self._experiment_offset
        self.store.write(episode)
        if evaluation:
            env_steps, sgd_steps = counters or (self.limiter.env_steps, self.limiter.sgd_steps)
            row.update(env_steps=env_steps, sgd_steps=sgd_steps)
            self.metrics.write(row, tb_prefix="eval", tb_step=self.limiter.env_steps)
            return
        if not episode.info.get("invalid", False):
            self.replay.insert(episode)
        with self._count_lock:
            self.limiter.add_env_steps(len(episode))
            self._episodes += 1
            env_steps, episodes = self.limiter.env_steps, self._episodes
        row.update(env_steps=env_steps, sgd_steps=self.limiter.sgd_steps, episodes=episodes)
        self.metrics.write(row, tb_prefix="train", tb_step=env_steps)
        if self.progress is not None:
            self.progress.episode(row["episode_return"])
        self._watch_health(episode, env_steps)
        if env_steps >= self.config.train.steps:
            self._collect_done.set()

    def _watch_health(self, episode: Episode, env_steps: int) -> None:
        """Joint health (wildwalk.health.monitor): a warning row in metrics.jsonl, TensorBoard and the console
        the moment a robot's joint crosses its threshold. A failure here is logged, never stops the run."""
        try:
            warnings = self.health.observe(episode)
        except Exception:  # noqa: BLE001
            import logging

            logging.getLogger(__name__).exception("joint health check failed on episode %s",
                                                  episode.info.get("episode_id"))
            return
        for warning in warnings:
            self.metrics.write({**warning, "time": self.elapsed(), "env_steps": env_steps},
                               tb_prefix=f"health/{warning['robot']}/{warning['joint']}/{warning['metric']}",
                               tb_step=env_steps)
            if self.progress is not None:
                self.progress.log(warning_message(warning))

    def _eval_due(self) -> bool:
        with self._eval_lock:
            if self._next_eval is None or self.limiter.env_steps < self._next_eval:
                return False
            every = self.config.train.eval_every_steps
            self._next_eval = (self.limiter.env_steps // every + 1) * every
            return True

    def _actor_loop(self, index: int) -> None:
        t = self.config.train
        env = build_training_env(self.config, seed=actor_seed(t.seed, index),
                                 env_steps=lambda: self.limiter.env_steps)
        policy = limit_reach(self._make_policy(), self._reach_stages, lambda: self.limiter.env_steps)
        actor = Actor(env, policy, self.weights, actor_id=index, seed=actor_seed(t.seed, index),
                      location=t.location or getattr(env.unwrapped, "location", None),
                      exploration=build_exploration(self.config))
        done = 0  # episodes run (lockstep: the rounds this actor has had)
        try:
            while not self._abort.is_set():
                if self._collect_done.is_set():
                    break
                if self.rounds is not None:
                    if not self.rounds.wait_turn(done, timeout=0.5):
                        continue
                    # _collect_done may have been set while this actor waited: the round is then never opened
                    self.rounds.hand_in(index, actor.run_episode(stop=self._abort))
                    done += 1
                    continue
                if not self.limiter.wait_for_actor(timeout=0.5):
                    continue
                self._collect(actor.run_episode(stop=self._abort))
        except BaseException as exc:  # noqa: BLE001 — reported by the learner thread, which stops the run
            self._errors.append(exc)
        finally:
            env.close()

    def _eval_loop(self, actors: list[threading.Thread]) -> None:
        """The learner core's own evaluator, whoever collects the training episodes (actor threads here, Ray
        actors, robots behind the gateway): every ``eval_every_steps`` env steps, ``eval_episodes`` episodes of
        the policy's mean action on a simulated robot of its own (another seed: another sensor-bias draw, start
        and textures) that never trains, from random starts (:func:`~wildwalk.config.evaluation_config`). A policy
        that only works on the robots it trained on shows as such, and no training robot is interrupted.

        It ends once collection has: an evaluation that falls due with the last training episode still runs, so
        every run ends with the evaluation of the policy it trained up to then."""
        t = self.config.train
        evaluator, frozen = None, FrozenWeights()
        evaluated_at = {"env_steps": self.limiter.env_steps}  # the reach of the policy evaluated (lockstep: its round)
        try:
            while not self._abort.is_set():
                due = self._next_evaluation(actors)
                if due is _EVAL_DONE:
                    break
                if due is _EVAL_WAIT:
                    continue
                counters, weights = due
                evaluated_at["env_steps"] = self.limiter.env_steps if counters is None else counters[0]
                if evaluator is None:
                    seed = actor_seed(t.seed, EVAL_ACTOR_INDEX)
                    eval_env = build_env(evaluation_config(self.config), seed=seed)
                    policy = limit_reach(self._make_policy(), self._reach_stages, lambda: evaluated_at["env_steps"])
                    evaluator = Actor(eval_env, policy, self.weights if weights is None else frozen,
                                      actor_id="eval", seed=seed,
                                      location=t.location or getattr(eval_env.unwrapped, "location", None))
                if weights is not None:
                    frozen.set(weights)
                for _ in range(t.eval_episodes):
                    self._collect(evaluator.run_episode(deterministic=True, stop=self._abort), evaluation=True,
                                  counters=counters)
        except BaseException as exc:  # noqa: BLE001 — reported by the learner thread, which stops the run
            self._errors.append(exc)
        finally:
            if evaluator is not None:
                evaluator.env.close()

    def _next_evaluation(self, actors: list[threading.Thread]):
        """The evaluation due now as (counters, weights), else _EVAL_WAIT (after a short wait) or _EVAL_DONE.

        Free-running: due when the env steps pass the next multiple of ``eval_every_steps`` (asked here, which
        advances the schedule), acting with the learner's weights as each episode starts, rows at the counts as
        they are written (None, None). In lockstep: the learner decides at a round boundary and hands over a copy of
        the weights and the counts there, so what is evaluated is the same in every run of the seed."""
        if self.rounds is not None:
            try:
                env_steps, sgd_steps, weights = self._eval_requests.get(timeout=0.2)
            except queue.Empty:
                # closed is set after the last put: seen closed, an empty queue has nothing more coming
                closed = self._eval_requests_closed.is_set() and self._eval_requests.empty()
                return _EVAL_DONE if closed else _EVAL_WAIT
            return (env_steps, sgd_steps), weights
        finished = self._collect_done.is_set() and not any(th.is_alive() for th in actors)
        # _eval_due() advances the schedule when it answers yes: ask once per pass, and once more after the actors
        # have finished (their last episode may have made an evaluation due).
        if self._eval_due():
            return None, None
        if finished:
            return _EVAL_DONE
        self._abort.wait(0.2)
        return _EVAL_WAIT

    def _lockstep_turn(self) -> None:
        """The learner's side of a lockstep round (called between its steps): take the round's episodes once all
        are in; once it has taken every step they entitle it to, ask for a due evaluation and open the next round
        (or, collection done, tell the evaluator nothing more comes)."""
        rounds = self.rounds
        if rounds.open:
            episodes = rounds.take(timeout=0.1)
            for episode in episodes or ():
                self._collect(episode)  # in actor order: replay's content and the counters are the same every run
            return
        if self.replay.num_steps and self.limiter.sgd_steps < self.limiter.allowed_sgd_steps():
            return  # this round's steps are still being taken
        if self._eval_due():
            self._eval_requests.put((self.limiter.env_steps, self.limiter.sgd_steps, self.weights.get_weights()))
        if self._collect_done.is_set():
            self._eval_requests_closed.set()
        else:
            rounds.open_next()

    def _make_policy(self):
        with self._learner_lock:
            return self.agent.make_policy()

    # ------------------------------------------------------------------ learner side
    def run(self) -> dict[str, Any]:
        """Train until ``train.steps`` env steps are collected and the learner has taken every step it is owed."""
        t = self.config.train
        self.progress = TrainingProgress(t.steps, start_steps=self.limiter.env_steps, quiet=self.quiet,
                                         log_every_s=t.log_every_s)
        if self.resume:
            self.progress.log(f"resumed {self.paths.root}: {self.limiter.env_steps:,} env steps from "
                              f"{len(self.store)} episode files, {self.limiter.sgd_steps:,} SGD steps from the "
                              "last checkpoint")
            if self._relabelled_on_resume:
                self.progress.log(f"{self._relabelled_on_resume:,} resumed episodes were paid under other reward "
                                  "settings: their rewards are recomputed for this run's task (from the reward inputs "
                                  "their files keep)")
            owed = self.limiter.allowed_sgd_steps() - self.limiter.sgd_steps
            if self.limiter.actors_wait and owed > 0:
                # The ratio is over the whole run: raising it on resume makes the actors wait at once, and the
                # learner then trains on a replay that does not change (it overfits within minutes,
                # docs/learning.md). Said here so that nobody mistakes the pause for a hang.
                self.progress.log(f"the learner owes {owed:,} SGD steps ({float(self.limiter.ratio):g} per env step "
                                  f"x {self.limiter.env_steps:,} env steps, {self.limiter.sgd_steps:,} taken): the "
                                  "actors wait until it has taken them, on the replay as it stands")
        if self.prior is not None:
            self.progress.log(f"prior data: {self.prior.num_episodes:,} episodes, {self.prior.num_steps:,} steps "
                              f"({', '.join(self.config.replay.prior_episodes)}), "
                              f"{self.config.replay.prior_fraction:g} of every batch; see {self.paths.prior}")
        if self.limiter.env_steps >= t.steps:
            self._collect_done.set()
        threads = [threading.Thread(target=self._actor_loop, args=(i,), name=f"actor-{i}", daemon=True)
                   for i in range(self.local_actors)]
        if t.eval_every_steps:
            threads.append(threading.Thread(target=self._eval_loop, args=(list(threads),), name="evaluator",
                                            daemon=True))
        for th in threads:
            th.start()
        chunk = self.config.dmpo.steps_per_call
        last_ckpt = last_log = last_progress = time.monotonic()
        ckpt_bucket = self.limiter.env_steps // t.checkpoint_every_steps if t.checkpoint_every_steps else 0
        log_sgd, log_env, sums, count = self.limiter.sgd_steps, self.limiter.env_steps, {}, 0
        interrupted = False
        previous_handlers = self._defer_stop_signals()
        try:
            while True:
                if self._stop_requested.is_set():
                    raise KeyboardInterrupt
                if self._errors:
                    raise self._errors[0]
                if self.rounds is not None:
                    self._lockstep_turn()
                done_collecting = self._collect_done.is_set() and not any(th.is_alive() for th in threads)
                owed = self.limiter.sgd_steps < self.limiter.allowed_sgd_steps()
                if done_collecting and (not owed or not self.replay.num_steps):
                    break
                granted = self.replay.num_steps and self.limiter.acquire_sgd_steps(chunk, timeout=0.1)
                if granted:
                    # A full chunk runs as one jitted call; a remainder (the end of the run) step by step, so that
                    # only two step functions are ever compiled.
                    sizes = [chunk] if granted == chunk else [1] * granted
                    terminal_reward = self._terminal_reward()
                    reach = scheduled(self._reach_stages, self.limiter.env_steps, 1.0)  # the actors' box now
                    for size in sizes:
                        batches = [self.sampler.sample(self.config.dmpo.batch_size, terminal_reward)
                                   for _ in range(size)]
                        with self._learner_lock:
                            learner_metrics = self.agent.learner.step_many(batches, reach)
                        for k, v in learner_metrics.items():
                            sums[k] = sums.get(k, 0.0) + v * size
                        count += size
                elif not self.replay.num_steps:
                    time.sleep(0.05)
                now = time.monotonic()
                if now - last_progress >= 0.25:
                    self.progress.update(self.limiter.env_steps, self.limiter.sgd_steps)
                    last_progress = now
                if now - last_log >= t.log_every_s:
                    self._log_learner(sums, count, now - last_log, log_env, log_sgd)
                    log_sgd, log_env, sums, count, last_log = self.limiter.sgd_steps, self.limiter.env_steps, {}, 0, now
                step_bucket = self.limiter.env_steps // t.checkpoint_every_steps if t.checkpoint_every_steps else 0
                if now - last_ckpt >= t.checkpoint_interval_s or step_bucket > ckpt_bucket:
                    self.checkpoint()
                    last_ckpt, ckpt_bucket = now, step_bucket
        except KeyboardInterrupt:
            interrupted = True
        finally:
            # interrupted or failed: truncate the episodes in flight (they are still stored); else let them end
            (self._abort if interrupted or self._errors else self._collect_done).set()
            self.limiter.close()
            for th in threads:
                th.join()
            if self.rounds is not None:  # a round stopped part-way: its episodes are kept all the same
                for episode in self.rounds.drain():
                    self._collect(episode)
            self._close_intake()
            if count:
                self._log_learner(sums, count, time.monotonic() - last_log, log_env, log_sgd)
            path = self.checkpoint()
            self.progress.close()
            self.progress.log(f"checkpoint {path} ({self.limiter.env_steps:,} env steps, "
                              f"{self.limiter.sgd_steps:,} SGD steps)")
            self.metrics.close()
            for sig, handler in previous_handlers.items():
                signal.signal(sig, handler)
        if self._errors:
            raise self._errors[0]
        return {"env_steps": self.limiter.env_steps, "sgd_steps": self.limiter.sgd_steps,
                "episodes": self._episodes, "interrupted": interrupted, "time": self.elapsed()}

    def _defer_stop_signals(self) -> dict:
        """While the learner runs, SIGINT / SIGTERM only *request* the stop, honoured between learner steps.

        Raised as KeyboardInterrupt at an arbitrary bytecode, a signal could land after the jitted step had
        consumed (donated) the old train state but before the new one was kept: the final checkpoint then had
        nothing to save ("Array has been deleted") and the run lost everything since its last periodic checkpoint.
        A second signal stops at once — unless it comes within ``DUPLICATE_SIGNAL_S`` of the first: Ctrl-C in a
        terminal signals every process of the foreground group, so a wrapper that forwards it (as
        ``benchmarks/learn_to_walk.py`` does) delivers it twice at once, and the run must still checkpoint.
        Returns the handlers to restore (none outside the main thread)."""
        if threading.current_thread() is not threading.main_thread():
            return {}
        first: list[float] = []

        def request_stop(signum, frame):
            if self._stop_requested.is_set() and (not first or time.monotonic() - first[0] > DUPLICATE_SIGNAL_S):
                raise KeyboardInterrupt
            if not first:
                first.append(time.monotonic())
            self._stop_requested.set()

        return {sig: signal.signal(sig, request_stop) for sig in (signal.SIGINT, signal.SIGTERM)}

    def _paid_as_now(self, episode: Episode) -> Episode:
        """A resumed episode with the rewards this run's task pays, recomputed exactly from the reward inputs its
        file keeps (:mod:`wildwalk.task.relabel`). Why: a resume may change a reward setting (``--task-fall-penalty``
        and the like are flags like any other), and a replay holding the old and the new rewards side by side would
        teach the critic two tasks at once; recomputing each time, from the file, stays right across any number of
        resumes. Files without the inputs (older versions) and ``gym:`` runs keep the rewards they were stored with."""
        if self.config.train.env != "op3-court":
            return episode
        from wildwalk.task.relabel import rewards_paid_now

        rewards = rewards_paid_now(episode.extras, len(episode), self.config.task)
        if rewards is None:
            return episode
        if np.allclose(rewards, episode.rewards, rtol=0, atol=1e-5):  # paid as now (float32 storage)
            return episode
        self._relabelled_on_resume += 1
        return dataclasses.replace(episode, rewards=rewards)

    def _terminal_reward(self, env_steps: int | None = None) -> float:
        """What the learner's batches add to each fall's reward at ``env_steps`` (default: now): the stored rewards
        charge task.fall_penalty, ``train.fall_penalty_ramp`` may ask for less so far (0 without a ramp)."""
        if not self._fall_penalty_stages:
            return 0.0
        final = self.config.task.fall_penalty
        env_steps = self.limiter.env_steps if env_steps is None else env_steps
        return final - scheduled(self._fall_penalty_stages, env_steps, final)

    def _log_learner(self, sums: dict, count: int, dt: float, env0: int, sgd0: int) -> None:
        # One read of each counter: the actors add env steps meanwhile, and a row's figures must belong together
        # (its fall penalty is the one its env steps call for).
        env_steps, sgd_steps = self.limiter.env_steps, self.limiter.sgd_steps
        row = {f"{k}": v / count for k, v in sums.items()} if count else {}
        row.update(
            learner=True,
            env_steps=env_steps,
            sgd_steps=sgd_steps,
            time=self.elapsed(),
            env_steps_per_s=(env_steps - env0) / dt if dt > 0 else 0.0,
            sgd_steps_per_s=(sgd_steps - sgd0) / dt if dt > 0 else 0.0,
            replay_steps=self.replay.num_steps,
        )
        if self.prior is not None:
            row["prior_replay_steps"] = self.prior.num_steps
        if self._fall_penalty_stages:
            row["fall_penalty"] = self.config.task.fall_penalty - self._terminal_reward(env_steps)
        self.metrics.write(row, tb_prefix="learner", tb_step=env_steps)
