"""The one-machine runner: actor threads and the learner in one process, no outside services.

Roles, as in Acme, talk only through narrow interfaces:

* **actors** (:class:`wildwalk.actor.Actor`, one thread each) fetch weights at each episode start from a
  :class:`LearnerWeights` source and hand whole episodes to :meth:`InlineRunner._collect`, which writes the
  episode to ``RUN/episodes/`` (durable, atomic) *before* it enters replay and is counted;
* **replay** (:class:`~wildwalk.replay.ReplayBuffer`) samples n-step batches;
* the **rate limiter** lets the learner (this process's main thread) take a gradient step only while
  ``sgd_steps < ratio × env_steps``; actors never wait unless ``replay.actors_wait`` (simulation) is set.

The learner checkpoints every ``checkpoint_interval_s`` and at exit (also on Ctrl-C / SIGTERM). ``resume=True``
rebuilds replay and the env-step count from ``episodes/`` (every episode ever collected — including those after
the last checkpoint) and the learner and its SGD-step count from the newest checkpoint.
"""

from __future__ import annotations

import dataclasses
import json
import signal
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

from wildwalk.actor import Actor
from wildwalk.config import RunConfig
from wildwalk.envs import make_env
from wildwalk.errors import WildwalkError
from wildwalk.replay import EpisodeStore, RateLimiter, ReplayBuffer
from wildwalk.training.checkpoint import CheckpointDir
from wildwalk.training.evaluation import episode_row
from wildwalk.training.metrics import MetricsLogger, read_metrics
from wildwalk.training.progress import TrainingProgress
from wildwalk.types import Episode

CHECKPOINT_FORMAT = 1


@dataclasses.dataclass(frozen=True)
class RunPaths:
    """The run directory layout (design.md's contract)."""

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


# SimConfig fields the env sets itself: location and context (from train.location / train.context, falling back to
# the sim section's), and the camera (on exactly for the vision agent).
_ENV_OWNED_SIM_FIELDS = ("location", "context", "camera")


# A second stop signal this soon after the first is the same request delivered twice (see _defer_stop_signals).
DUPLICATE_SIGNAL_S = 2.0

# The periodic evaluation's robot is seeded seed·1000 + this; training actors use seed·1000 + 0, 1, 2, ...
EVAL_ROBOT_SEED_OFFSET = 999


def build_env(config: RunConfig, seed: int, context: str | None = None):
    """The run's environment; on the OP3 court with the run's task and simulator settings."""
    t = config.train
    if t.env != "op3-court":
        return make_env(t.env, seed=seed)
    kwargs: dict[str, Any] = {"config": config.task}
    location, context = t.location, context or t.context
    if config.sim is not None:
        sim = dataclasses.asdict(config.sim)
        location = location or sim["location"]
        context = context or sim["context"]
        kwargs["sim_options"] = {k: v for k, v in sim.items() if k not in _ENV_OWNED_SIM_FIELDS}
    return make_env(t.env, agent=t.agent, seed=seed, location=location, context=context, **kwargs)


def build_agent(config: RunConfig, env):
    from wildwalk.agents.dmpo.agent import DMPOAgent  # JAX: imported only when an agent is built

    return DMPOAgent(config.dmpo, env.observation_space, env.action_space, seed=config.train.seed)


def is_training_episode(episode: Episode) -> bool:
    """Counted as collected experience (and so as env steps for the rate limiter)."""
    return not episode.info.get("eval", False)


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
        self.config = config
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
        self.limiter = RateLimiter(r.sgd_per_env_step, r.min_replay_steps, r.actors_wait, env_steps, sgd_steps)
        self.metrics = MetricsLogger(self.paths.root)
        self.progress: TrainingProgress | None = None
        self._start = time.monotonic()
        self._collect_done = threading.Event()  # target reached: actors stop between episodes
        self._abort = threading.Event()  # interrupted: actors truncate the current episode and stop
        self._errors: list[BaseException] = []
        # Hook for the distributed runners (wildwalk.distributed): how many actor threads run here (0: episodes
        # come only through insert_episode, from the gateway or Ray actors), and a stop request from another thread.
        self.local_actors = t.actors if local_actors is None else int(local_actors)
        self._stop_requested = threading.Event()
        self._intake = threading.Condition()  # insert_episode calls in flight, and whether new ones are refused
        self._intake_busy, self._intake_closed = 0, False
        eval_every = t.eval_every_steps
        self._next_eval = (env_steps // eval_every + 1) * eval_every if eval_every else None
        self._eval_lock = threading.Lock()
        self._count_lock = threading.Lock()

    # ------------------------------------------------------------------ set-up
    def _prepare_run_dir(self) -> None:
        root = self.paths.root
        if self.resume:
            if not self.paths.config.exists():
                raise WildwalkError(f"--resume: {self.paths.config} does not exist (no run to resume in {root})")
        elif self.paths.episodes.exists() and any(self.paths.episodes.iterdir()):
            raise WildwalkError(
                f"{root} already holds a run ({self.paths.episodes} is not empty): pass --resume to continue it "
                "or choose another --run-dir"
            )
        root.mkdir(parents=True, exist_ok=True)
        self.config.save(self.paths.config)

    def _restore(self) -> tuple[int, int, int, float, float]:
        """(env steps, sgd steps, episodes, elapsed seconds, experiment seconds) for a fresh or a resumed run."""
        if not self.resume:
            return 0, 0, 0, 0.0, 0.0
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
        for path in reversed(to_load):
            episode = self.store.load(path)
            if episode is not None:
                self.replay.insert(episode)
        sgd_steps = 0
        found = self.checkpoints.load_latest()
        if found is not None:
            state, path = found
            load_learner_state(self.agent.learner, state, path)
            sgd_steps = int(state["counters"]["sgd_steps"])
            self.replay.set_rng_state(json.loads(state["replay_rng"]))
        rows = read_metrics(self.paths.metrics)
        elapsed = max((row.get("time", 0.0) or 0.0 for row in rows), default=0.0)
        # Each process's envs start their experiment clock at 0: carry the earlier segments' experiment time on.
        experiment = max((row.get("experiment_time") or 0.0 for row in rows), default=0.0)
        return env_steps, sgd_steps, episodes, float(elapsed), float(experiment)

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
            return self.checkpoints.save(state, step=self.limiter.sgd_steps)

    # ------------------------------------------------------------------ actor side
    def insert_episode(self, episode: Episode) -> None:
        """An episode collected outside this process (gateway, Ray actor): on disk, then replay and counters.

        Raises :class:`RunnerClosed` — before anything is written — once :meth:`run` is finishing, so a caller
        knows the episode was not taken (a robot keeps it and sends it to the resumed run)."""
        with self._intake:
            if self._intake_closed:
                raise RunnerClosed("the learner has stopped taking episodes (run finishing)")
            self._intake_busy += 1
        try:
            self._collect(episode, evaluation=bool(episode.info.get("eval", False)))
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

    def _collect(self, episode: Episode, evaluation: bool = False) -> None:
        """An episode's way in: disk first (nothing lost), then replay and the counters, then the logs."""
        episode.info["eval"] = evaluation
        self.store.write(episode)
        row = {**episode_row(episode), "time": self.elapsed(), "eval": evaluation}
        if row.get("experiment_time") is not None:  # continued across resumes, like "time"
            row["experiment_time"] += self._experiment_offset
        if evaluation:
            row.update(env_steps=self.limiter.env_steps, sgd_steps=self.limiter.sgd_steps)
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
        if env_steps >= self.config.train.steps:
            self._collect_done.set()

    def _eval_due(self) -> bool:
        with self._eval_lock:
            if self._next_eval is None or self.limiter.env_steps < self._next_eval:
                return False
            every = self.config.train.eval_every_steps
            self._next_eval = (self.limiter.env_steps // every + 1) * every
            return True

    def _actor_loop(self, index: int) -> None:
        t = self.config.train
        env = build_env(self.config, seed=t.seed * 1000 + index)
        actor = Actor(env, self._make_policy(), self.weights, actor_id=index, seed=t.seed * 1000 + index,
                      location=t.location or getattr(env.unwrapped, "location", None),
                      noise_exponent=self.config.dmpo.exploration_noise_exponent)
        evaluator = None
        try:
            while not self._abort.is_set():
                # Evaluation first: an evaluation that falls due with the last training episode still runs, so
                # every run ends with the evaluation of the policy it trained up to then. It runs on a robot of its
                # own (another seed: another sensor-bias draw, start and textures) that never trains: a policy
                # that only works on the robots it trained on shows as such, and the training robots' reset-free
                # episodes are not interrupted by evaluation get-ups.
                if index == 0 and self._eval_due():
                    if evaluator is None:
                        seed = t.seed * 1000 + EVAL_ROBOT_SEED_OFFSET
                        eval_env = build_env(self.config, seed=seed)
                        evaluator = Actor(eval_env, self._make_policy(), self.weights, actor_id="eval", seed=seed,
                                          location=t.location or getattr(eval_env.unwrapped, "location", None))
                    for _ in range(t.eval_episodes):
                        self._collect(evaluator.run_episode(deterministic=True, stop=self._abort), evaluation=True)
                    continue
                if self._collect_done.is_set():
                    break
                if not self.limiter.wait_for_actor(timeout=0.5):
                    continue
                self._collect(actor.run_episode(stop=self._abort))
        except BaseException as exc:  # noqa: BLE001 — reported by the learner thread, which stops the run
            self._errors.append(exc)
        finally:
            env.close()
            if evaluator is not None:
                evaluator.env.close()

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
            owed = self.limiter.allowed_sgd_steps() - self.limiter.sgd_steps
            if self.limiter.actors_wait and owed > 0:
                # The ratio is over the whole run: raising it on resume makes the actors wait at once, and the
                # learner then trains on a replay that does not change (it overfitted within minutes: tele-g,
                # docs/learning.md). Said here so that nobody mistakes the pause for a hang.
                self.progress.log(f"the learner owes {owed:,} SGD steps ({float(self.limiter.ratio):g} per env step "
                                  f"x {self.limiter.env_steps:,} env steps, {self.limiter.sgd_steps:,} taken): the "
                                  "actors wait until it has taken them, on the replay as it stands")
        if self.limiter.env_steps >= t.steps:
            self._collect_done.set()
        threads = [threading.Thread(target=self._actor_loop, args=(i,), name=f"actor-{i}", daemon=True)
                   for i in range(self.local_actors)]
        for th in threads:
            th.start()
        last_ckpt = last_log = last_progress = time.monotonic()
        log_sgd, log_env, sums, count = self.limiter.sgd_steps, self.limiter.env_steps, {}, 0
        interrupted = False
        previous_handlers = self._defer_stop_signals()
        try:
            while True:
                if self._stop_requested.is_set():
                    raise KeyboardInterrupt
                if self._errors:
                    raise self._errors[0]
                done_collecting = self._collect_done.is_set() and not any(th.is_alive() for th in threads)
                owed = self.limiter.sgd_steps < self.limiter.allowed_sgd_steps()
                if done_collecting and (not owed or not self.replay.num_steps):
                    break
                if self.replay.num_steps and self.limiter.acquire_sgd_step(timeout=0.1):
                    batch = self.replay.sample(self.config.dmpo.batch_size)
                    with self._learner_lock:
                        learner_metrics = self.agent.learner.step(batch)
                    for k, v in learner_metrics.items():
                        sums[k] = sums.get(k, 0.0) + v
                    count += 1
                elif not self.replay.num_steps:
                    time.sleep(0.05)
                now = time.monotonic()
                if now - last_progress >= 0.25:
                    self.progress.update(self.limiter.env_steps, self.limiter.sgd_steps)
                    last_progress = now
                if now - last_log >= t.log_every_s:
                    self._log_learner(sums, count, now - last_log, log_env, log_sgd)
                    log_sgd, log_env, sums, count, last_log = self.limiter.sgd_steps, self.limiter.env_steps, {}, 0, now
                if now - last_ckpt >= t.checkpoint_interval_s:
                    self.checkpoint()
                    last_ckpt = now
        except KeyboardInterrupt:
            interrupted = True
        finally:
            # interrupted or failed: truncate the episodes in flight (they are still stored); else let them end
            (self._abort if interrupted or self._errors else self._collect_done).set()
            self.limiter.close()
            for th in threads:
                th.join()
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

    def _log_learner(self, sums: dict, count: int, dt: float, env0: int, sgd0: int) -> None:
        row = {f"{k}": v / count for k, v in sums.items()} if count else {}
        row.update(
            learner=True,
            env_steps=self.limiter.env_steps,
            sgd_steps=self.limiter.sgd_steps,
            time=self.elapsed(),
            env_steps_per_s=(self.limiter.env_steps - env0) / dt if dt > 0 else 0.0,
            sgd_steps_per_s=(self.limiter.sgd_steps - sgd0) / dt if dt > 0 else 0.0,
            replay_steps=self.replay.num_steps,
        )
        self.metrics.write(row, tb_prefix="learner", tb_step=self.limiter.env_steps)
