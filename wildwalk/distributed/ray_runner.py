"""``wildwalk train --actors N``: the learner, its replay and N simulated robots as Ray actors — on a local Ray
instance started for the run, or on an existing cluster (``--ray-address``).

The protocol is the paper's and the one-machine runner's, unchanged: each robot actor asks the learner for
weights at every episode start (and gets nothing back when it already has the newest), runs a whole episode with
:class:`wildwalk.actor.Actor`, and hands it to the learner at its end; the learner is one
:class:`~wildwalk.training.inline.InlineRunner` with no local actors, so its single rate limiter counts the sum of
every actor's steps, and the durable episode store, checkpoints, metrics and ``--resume`` are the same code.

Why Ray rather than processes of our own: it places actors on a cluster's machines, moves episodes and weights
between them without a hand-written protocol, and tells us when an actor's process died (``RayActorError``), so
the supervisor here is only policy: a crashed actor is restarted with the same id and location (and a new seed),
the number of actors can change while training runs (:meth:`RayRunner.add_actor`, :meth:`RayRunner.remove_actor`,
or a number written to ``RUN/actors``), and every change is a line in ``RUN/actors.jsonl``. Per-actor training
rows are in ``metrics.jsonl`` (their ``actor`` and ``location`` fields) and a per-actor summary comes back from
:meth:`RayRunner.run`.

Resources: robots and learner ask Ray for ``cpus_per_actor`` / ``learner_cpus`` CPUs (default 0, so any number
of them fit on a small machine; give real numbers on a cluster so Ray spreads them). The local instance is
started with the dashboard off, a small object store, token authentication and every port on loopback
(:func:`init_ray`); joining a cluster requires token authentication (:func:`check_cluster_auth`).
"""

from __future__ import annotations

import json
import logging
import os
import threading
import time
from pathlib import Path
from typing import Any

from wildwalk.builders import actor_seed, refuse_court_curriculum
from wildwalk.config import RunConfig

log = logging.getLogger(__name__)

OBJECT_STORE_BYTES = 128 << 20


# ---------------------------------------------------------------------------------------------------- the cluster
# What Ray itself is told to do so that nobody but this run can use the cluster (README, SECURITY):
# token authentication on every connection, and — for the local instance — every port on loopback.
AUTH_MODE_ENV = "RAY_AUTH_MODE"
AUTH_TOKEN_ENV = "RAY_AUTH_TOKEN"
AUTH_TOKEN_PATH_ENV = "RAY_AUTH_TOKEN_PATH"
LOOPBACK = "127.0.0.1"
# Ray on Linux treats 127.0.0.1 as "this node's reachable IP" and so listens on every interface; its single-machine
# mode (the default on macOS and Windows) is the supported way to keep every server on loopback.
_CLUSTER_MODE_ENV = "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"


def _worker_env() -> dict[str, str]:
    repo = str(Path(__file__).resolve().parents[2])  # so workers import this checkout's wildwalk
    return {"PYTHONPATH": os.pathsep.join(p for p in (repo, os.environ.get("PYTHONPATH")) if p),
            "JAX_PLATFORMS": os.environ.get("JAX_PLATFORMS", "cpu")}


def _has_ray_token() -> bool:
    path = os.environ.get(AUTH_TOKEN_PATH_ENV)
    return bool(os.environ.get(AUTH_TOKEN_ENV)) or bool(path and Path(path).is_file()) \
        or (Path.home() / ".ray" / "auth_token").is_file()


def check_cluster_auth(address: str) -> None:
    """Refuse to join a cluster (``--ray-address``) without token authentication: any process that can reach an
    unauthenticated Ray cluster runs code in it, as the user the cluster runs as."""
    from wildwalk.errors import WildwalkError

    if os.environ.get(AUTH_MODE_ENV, "").lower() != "token":
        raise WildwalkError(f"--ray-address {address}: set {AUTH_MODE_ENV}=token (and start the cluster with it): "
                            "wildwalk joins only clusters with token authentication")
    if not _has_ray_token():
        raise WildwalkError(f"--ray-address {address}: no Ray token: run `ray get-auth-token` on the head node and "
                            f"put it in ~/.ray/auth_token or a file named by {AUTH_TOKEN_PATH_ENV}")


def warn_public_nodes(nodes: list[dict]) -> list[str]:
    """Node addresses of a joined cluster that are reachable from the internet (not private, loopback or
    link-local): Ray's ports listen there, so a firewall must guard them. Logged, and returned for tests."""
    import ipaddress

    public = []
    for node in nodes:
        address = str(node.get("NodeManagerAddress", ""))
        try:
            ip = ipaddress.ip_address(address)
        except ValueError:
            continue
        if not (ip.is_private or ip.is_loopback or ip.is_link_local):
            public.append(address)
    if public:
        log.warning("Ray nodes listen on public addresses %s: firewall Ray's ports to the cluster's machines",
                    ", ".join(public))
    return public


_local_token: str | None = None


def init_ray(address: str | None, quiet: bool = True) -> None:
    """Start a local Ray instance for this run (``address`` None) or join ``address``.

    Local: token authentication on, with a random token that lives only in this process's environment (Ray's
    processes inherit it; it is never written to disk), and every Ray server bound to 127.0.0.1. The token is made
    once per process: Ray's token loader keeps the first one it reads."""
    import secrets

    import ray
    import ray._private.ray_constants as ray_constants

    global _local_token
    kwargs: dict[str, Any] = {"address": address, "runtime_env": {"env_vars": _worker_env()},
                              "log_to_driver": not quiet, "logging_level": logging.WARNING}
    if address is not None:
        check_cluster_auth(address)
        ray.init(**kwargs)
        warn_public_nodes(ray.nodes())
        return
    if _local_token is None:
        _local_token = os.environ.get(AUTH_TOKEN_ENV) or secrets.token_urlsafe(32)
    os.environ[AUTH_MODE_ENV] = "token"
    os.environ[AUTH_TOKEN_ENV] = _local_token
    os.environ.pop(AUTH_TOKEN_PATH_ENV, None)
    previous_mode, previous_cluster = os.environ.get(_CLUSTER_MODE_ENV), ray_constants.ENABLE_RAY_CLUSTER
    os.environ[_CLUSTER_MODE_ENV] = "0"  # for the processes Ray starts
    ray_constants.ENABLE_RAY_CLUSTER = False  # for this one (read when ray was imported)
    try:
        ray.init(**kwargs, num_cpus=max(2, os.cpu_count() or 2), include_dashboard=False,
                 dashboard_host=LOOPBACK, _node_ip_address=LOOPBACK, object_store_memory=OBJECT_STORE_BYTES)
    finally:
        ray_constants.ENABLE_RAY_CLUSTER = previous_cluster
        if previous_mode is None:
            os.environ.pop(_CLUSTER_MODE_ENV, None)
        else:
            os.environ[_CLUSTER_MODE_ENV] = previous_mode


# ---------------------------------------------------------------------------------------------------- the actors
class LearnerService:
    """Inside a Ray actor: the inline runner (no local actors) training in a thread, and the calls robots make."""

    def __init__(self, config_json: str, run_dir: str, resume: bool):
        from wildwalk.training.inline import InlineRunner

        self.runner = InlineRunner(RunConfig.from_json(config_json), run_dir, resume=resume, quiet=True,
                                   local_actors=0)
        self.summary: dict | None = None
        self.error: str | None = None
        self._thread = threading.Thread(target=self._train, name="learner", daemon=True)
        self._thread.start()

    def _train(self) -> None:
        try:
            self.summary = self.runner.run()
        except BaseException as exc:  # noqa: BLE001 — reported to the driver by status()
            self.error = f"{type(exc).__name__}: {exc}"
            log.exception("learner failed")

    def get_weights(self, have_version: int) -> tuple[int, Any] | None:
        """The newest weights, or None when ``have_version`` is the newest (no transfer)."""
        version, params = self.runner.weights.get_weights()
        return None if version == have_version else (version, params)

    def may_act(self, timeout_s: float = 1.0) -> bool:
        """Before an episode: False while the actor must wait (``replay.actors_wait``) or once training is done."""
        if self.summary is not None or self.runner.limiter.closed:
            return False
        if self.runner.limiter.env_steps >= self.runner.config.train.steps:
            return False  # the step target is reached: robots stop between episodes, the learner finishes
        return self.runner.limiter.wait_for_actor(timeout=timeout_s)

    def insert_episode(self, episode) -> int:
        """Durable first (the runner writes the file), then replay and the counters; returns the env steps.
        After training ended an episode still in flight is only stored (a resumed run counts it)."""
        from wildwalk.training.inline import RunnerClosed

        try:
            self.runner.insert_episode(episode)
        except RunnerClosed:
            self.runner.store.write(episode)  # nothing was written yet: store it now, a resumed run counts it
        return self.runner.limiter.env_steps

    def status(self) -> dict[str, Any]:
        return {"env_steps": self.runner.limiter.env_steps, "sgd_steps": self.runner.limiter.sgd_steps,
                "done": self.summary is not None or self.error is not None, "error": self.error,
                "summary": self.summary}

    def stop(self, timeout_s: float = 120.0) -> dict | None:
        self.runner.stop()
        self._thread.join(timeout_s)
        return self.summary


class RobotService:
    """Inside a Ray actor: one simulated robot running whole episodes with the learner's newest weights."""

    def __init__(self, config_json: str, learner, actor_id: str, seed: int, location: str | None):
        from wildwalk.actor import Actor
        import ray

        from wildwalk.builders import build_acting_policy, build_exploration, build_training_env

        config = RunConfig.from_json(config_json)
        self.learner = learner
        self.env = build_training_env(config, seed=seed, location=location)
        self.weights = _LearnerWeights(learner)
        version, params = self.weights.get_weights()
        # the learner's env-step count (the clock of train.action_reach_ramp), from each insert's reply
        self.learner_env_steps = int(ray.get(learner.status.remote())["env_steps"])
        policy = build_acting_policy(config, self.env, version, params, lambda: self.learner_env_steps)
        self.actor = Actor(self.env, policy, self.weights,
                           actor_id=actor_id, seed=seed, location=location,
                           exploration=build_exploration(config))
        self._stop = threading.Event()
        self.episodes = self.steps = 0
        self.steps_target = config.train.steps

    def run(self, max_episodes: int | None = None) -> dict[str, int]:
        import ray

        def sink(episode):
            self.learner_env_steps = int(ray.get(self.learner.insert_episode.remote(episode)))
            self.episodes += 1
            self.steps += len(episode)

        def before_episode() -> bool:
            while not self._stop.is_set():
                if ray.get(self.learner.may_act.remote(1.0)):
                    return True
                status = ray.get(self.learner.status.remote())
                if status["done"] or status["env_steps"] >= self.steps_target:
                    return False
            return False

        self.actor.run(sink, self._stop, before_episode=before_episode, max_episodes=max_episodes)
        self.env.close()
        return {"episodes": self.episodes, "steps": self.steps}

    def stop(self) -> None:
        """End the episode in flight (it is still handed over) and return from :meth:`run`."""
        self._stop.set()

    def pid(self) -> int:
        return os.getpid()


class _LearnerWeights:
    """The Actor's weights source in a Ray robot: one call to the learner, no transfer when nothing changed."""

    def __init__(self, learner):
        self.learner = learner
        self._current: tuple[int, Any] | None = None

    def get_weights(self) -> tuple[int, Any]:
        import ray

        got = ray.get(self.learner.get_weights.remote(self._current[0] if self._current else -1))
        if got is not None:
            self._current = got
        return self._current


# ---------------------------------------------------------------------------------------------------- the driver
class RayRunner:
    """Starts (or joins) Ray, the learner actor and N robot actors, and supervises them until the run is done."""

    def __init__(self, config: RunConfig, run_dir: str | Path, resume: bool = False, quiet: bool = False,
                 address: str | None = None, locations: list[str] | None = None, num_actors: int | None = None,
                 cpus_per_actor: float = 0.0, learner_cpus: float = 0.0, poll_s: float = 0.5):
        import ray

        refuse_court_curriculum(config)
        self.config, self.run_dir, self.quiet = config, Path(run_dir), quiet
        self.locations = list(locations or []) or [config.train.location or None]
        self.cpus_per_actor, self.poll_s = cpus_per_actor, poll_s
        self._started_ray = not ray.is_initialized()
        if self._started_ray:
            init_ray(address, quiet)
        self._config_json = config.to_json()
        self.learner = ray.remote(LearnerService).options(num_cpus=learner_cpus, max_concurrency=64).remote(
            self._config_json, str(self.run_dir), resume)
        ray.get(self.learner.status.remote())  # wait until it is built (errors surface here)
        self._lock = threading.Lock()
        self._actors: dict[str, dict[str, Any]] = {}  # id -> {handle, ref, location, seed, restarts, ...}
        self._next_index = 0
        self.finished_actors: dict[str, dict] = {}  # per-actor counts of actors that are gone
        self._events = open(self.run_dir / "actors.jsonl", "a", buffering=1)
        self._control = self.run_dir / "actors"
        self._control_stamp: float | None = None
        self.initial_actors = num_actors if num_actors is not None else config.train.actors

    # ------------------------------------------------------------------ actors come and go
    def _event(self, event: str, actor_id: str, **fields: Any) -> None:
        row = {"time": time.time(), "event": event, "actor": actor_id, **fields}
        self._events.write(json.dumps(row, sort_keys=True) + "\n")
        if not self.quiet:
            print(f"actor {actor_id}: {event}" + (f" ({fields})" if fields else ""), flush=True)

    def _spawn(self, actor_id: str, location: str | None, seed: int) -> dict[str, Any]:
        import ray

        handle = ray.remote(RobotService).options(num_cpus=self.cpus_per_actor, max_concurrency=2,
                                                  name=None).remote(self._config_json, self.learner, actor_id, seed,
                                                                    location)
        return {"handle": handle, "ref": handle.run.remote(), "location": location, "seed": seed}

    def add_actor(self, location: str | None = None) -> str:
        """Start one more robot (at ``location``, default: the next of ``--locations`` in turn); returns its id."""
        with self._lock:
            index = self._next_index
            self._next_index += 1
            if location is None:
                location = self.locations[index % len(self.locations)]
            actor_id = f"ray-{index}"
            seed = actor_seed(self.config.train.seed, index)
            self._actors[actor_id] = {**self._spawn(actor_id, location, seed), "restarts": 0}
        self._event("added", actor_id, location=location, seed=seed)
        return actor_id

    def remove_actor(self, actor_id: str, wait_s: float = 60.0) -> dict | None:
        """Stop robot ``actor_id`` after its episode in flight (which is kept); returns its counts."""
        import ray

        with self._lock:
            entry = self._actors.pop(actor_id, None)
        if entry is None:
            raise KeyError(f"no actor {actor_id!r}; running: {sorted(self._actors)}")
        counts = None
        try:
            ray.get(entry["handle"].stop.remote(), timeout=wait_s)
            counts = ray.get(entry["ref"], timeout=wait_s)
        except Exception as exc:  # noqa: BLE001 — it died meanwhile: nothing more to stop
            log.warning("actor %s did not stop cleanly: %s", actor_id, exc)
        ray.kill(entry["handle"])
        self._event("removed", actor_id, **(counts or {}))
        self.finished_actors[actor_id] = {**(counts or {}), "restarts": entry["restarts"]}
        return counts

    def actor_ids(self) -> list[str]:
        with self._lock:
            return sorted(self._actors)

    def actor_pid(self, actor_id: str) -> int:
        import ray

        return ray.get(self._actors[actor_id]["handle"].pid.remote())

    def _restart_crashed(self) -> None:
        import ray

        with self._lock:
            entries = list(self._actors.items())
        refs = {e["ref"]: actor_id for actor_id, e in entries}
        if not refs:
            return
        finished, _ = ray.wait(list(refs), num_returns=len(refs), timeout=0)
        for ref in finished:
            actor_id = refs[ref]
            try:
                counts = ray.get(ref)
                crashed = None
            except Exception as exc:  # noqa: BLE001 — RayActorError (process died) or an error in the actor
                crashed = f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}"
            with self._lock:
                entry = self._actors.get(actor_id)
                if entry is None or entry["ref"] is not ref:
                    continue
                if crashed is None:  # finished normally (training done): it is not coming back
                    self._actors.pop(actor_id)
                    self.finished_actors[actor_id] = {**counts, "restarts": entry["restarts"]}
                    finished_normally = True
                else:
                    finished_normally = False
                    entry["restarts"] += 1
                    seed = entry["seed"] + 100_003 * entry["restarts"]  # a new seed: not the same episodes again
                    ray.kill(entry["handle"])
                    entry.update(self._spawn(actor_id, entry["location"], seed))
            if finished_normally:
                self._event("finished", actor_id, **counts)
                continue
            self._event("restarted", actor_id, reason=crashed, restarts=entry["restarts"], seed=seed)

    def _apply_control_file(self) -> None:
        """``RUN/actors`` holds a number: grow or shrink to it (newest removed first)."""
        try:
            stamp = self._control.stat().st_mtime
        except FileNotFoundError:
            return
        if stamp == self._control_stamp:
            return
        self._control_stamp = stamp
        try:
            target = int(self._control.read_text().strip())
        except ValueError:
            log.warning("%s should hold a number of actors, got %r", self._control, self._control.read_text())
            return
        while len(self.actor_ids()) < target:
            self.add_actor()
        while len(self.actor_ids()) > max(target, 0):
            self.remove_actor(max(self.actor_ids(), key=lambda a: int(a.split("-")[-1])))

    # ------------------------------------------------------------------ the run
    def status(self) -> dict[str, Any]:
        import ray

        return ray.get(self.learner.status.remote())

    def run(self, on_poll=None) -> dict[str, Any]:
        """Supervise until the learner is done (step target) or interrupted; ``on_poll(self)`` is called every
        poll (tests use it to add, remove and kill actors mid-run). Returns the runner's summary plus
        ``actors`` (per-actor episodes, steps and restarts)."""
        import ray

        interrupted = False
        try:
            for _ in range(self.initial_actors - len(self.actor_ids())):
                self.add_actor()
            while True:
                status = self.status()
                if status["done"]:
                    break
                self._restart_crashed()
                self._apply_control_file()
                if on_poll is not None:
                    on_poll(self)
                time.sleep(self.poll_s)
        except KeyboardInterrupt:
            interrupted = True
        finally:
            for actor_id in self.actor_ids():
                self.remove_actor(actor_id)
            summary = ray.get(self.learner.stop.remote())
            status = self.status()
            self._events.close()
            ray.kill(self.learner)
            if self._started_ray:
                ray.shutdown()
        if status["error"]:
            from wildwalk.errors import WildwalkError

            raise WildwalkError(f"learner failed: {status['error']}")
        summary = dict(summary or {})
        summary["interrupted"] = interrupted or summary.get("interrupted", False)
        summary["actors"] = dict(self.finished_actors)  # per actor: episodes, steps, restarts
        return summary
