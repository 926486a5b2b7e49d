"""The run configuration: one frozen dataclass per part, composed into :class:`RunConfig`, saved as config.json.

Each part owns its defaults and validation (``SimConfig`` in :mod:`wildwalk.robot.sim_op3`, ``TaskConfig`` in
:mod:`wildwalk.task.config`, ``DMPOConfig`` in :mod:`wildwalk.agents.dmpo.config`); this module adds the two
that belong to training — :class:`ReplayConfig` and :class:`TrainConfig` — and the generic machinery:

* a JSON round trip (``to_json`` / ``from_json``) so ``config.json`` states exactly what a run did;
* coercion of JSON values and command-line strings to each field's declared type, refusing a wrong type, an
  unknown field or a value the part rejects with a :class:`~wildwalk.errors.ConfigError` that names the field as
  ``section.field`` and the allowed values;
* one command-line flag per field (:func:`add_config_arguments`), so every learning setting is a flag without a
  hand-written list that could drift from the dataclasses.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib
import json
import math
import types
import typing
from pathlib import Path
from typing import Any

from wildwalk.agents.dmpo.config import DMPOConfig
from wildwalk.errors import ConfigError
from wildwalk.task.config import AGENTS, TaskConfig


def _optional(module: str, name: str):
    """A part's config class if that part is installed in this checkout (the simulator is optional)."""
    try:
        return getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError):
        return None


SimConfig = _optional("wildwalk.robot.sim_op3", "SimConfig")


@dataclasses.dataclass(frozen=True)
class ReplayConfig:
    """Replay memory, the episode store and the rate limiter. (n-step and discount are DMPO's: one source.)"""

    capacity_steps: int = 200_000  # steps kept in memory (a vision step is ~25 kB: 200k ≈ 5 GB); disk keeps all
    min_replay_steps: int = 1_000  # the learner waits for this many env steps first
    sgd_per_env_step: float = 0.25  # the paper's ratio: gradient steps ≤ ¼ × environment steps
    # Actors in this process or on Ray wait at episode starts until the learner has taken every step it is owed, so
    # the ratio is exact and a curve in env steps does not depend on the machine's load. Robots behind the gateway
    # never wait (a robot standing still mid-run is worse than a slightly stale policy).
    actors_wait: bool = True
    compress_episodes: bool = True  # zlib the episode files (images compress well; costs CPU on write)
    # Episodes of earlier runs (run or episodes directories, any robot), loaded read-only into a second replay that
    # every batch mixes in, rewards recomputed for this run's task (RLPD-style; wildwalk.training.prior_data).
    prior_episodes: tuple[str, ...] = dataclasses.field(  # earlier runs' RUN or episodes/ dirs; repeat the flag
        default=(), metadata={"repeatable": True})
    prior_fraction: float = 0.5  # share of every batch drawn from the prior episodes (RLPD: half)
    prior_capacity_steps: int = 200_000  # prior steps kept in memory: each source's newest episodes first
    prior_include_eval: bool = False  # also use the prior runs' evaluation episodes (mean action, teleport starts)

    def __post_init__(self) -> None:
        _int_at_least(self, "capacity_steps", 2)
        _int_at_least(self, "min_replay_steps", 1)
        _int_at_least(self, "prior_capacity_steps", 2)
        v = self.sgd_per_env_step
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
            raise ConfigError("sgd_per_env_step", v, "a finite number > 0 (gradient steps per environment step)")
        paths = self.prior_episodes
        if not isinstance(paths, tuple) or not all(isinstance(x, str) and x.strip() for x in paths):
            raise ConfigError("prior_episodes", paths, "run or episode directories (non-empty paths; none: '')")
        v = self.prior_fraction
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0 < v < 1:
            raise ConfigError("prior_fraction", v, "a number in (0, 1): the share of each batch from prior episodes")
        if not isinstance(self.prior_include_eval, bool):
            raise ConfigError("prior_include_eval", self.prior_include_eval, "true | false")


@dataclasses.dataclass(frozen=True)
class TrainConfig:
    """What to train, for how long, and how often to checkpoint, evaluate and log."""

    env: str = "op3-court"  # "op3-court" or "gym:ENV_ID"
    agent: str = "vision"  # vision | pose | blind (OP3 court only)
    steps: int = 1_000_000  # environment steps to collect in total (a resumed run counts what it has)
    seed: int = 0  # seeds the agent, the replay sampler and each actor's env and exploration
    location: str | None = None  # the court's location (OP3 court; None: the env's default)
    context: str | None = None  # the env's context for training episodes (None: the default)
    actors: int = 1  # actor threads, each with its own env (one machine)
    checkpoint_interval_s: float = 300.0  # the learner's full state at most this long apart (and at exit)
    # Also a checkpoint each time the env steps pass a multiple of this (0: by time only). Checkpoints by time fall
    # at env steps that depend on the machine's load; picking a checkpoint by evaluation wants them by env steps.
    checkpoint_every_steps: int = 0
    keep_checkpoints: int = 3  # the newest this many checkpoints are kept; 0: all (to pick the best by evaluation)
    eval_every_steps: int = 20_000  # evaluation episodes (mean action) every this many env steps; 0: never
    eval_episodes: int = 1  # episodes per periodic evaluation
    log_every_s: float = 10.0  # learner diagnostics and throughput rows in metrics.jsonl / TensorBoard
    init_from: str | None = None  # RUN or checkpoint file: start the networks from it (fine-tuning; not --resume)
    # A larger court early in reset-free training (simulated OP3, inline runner; wildwalk.training.court_curriculum):
    # walls moved between episodes, never the robot; evaluations always use the run's court.
    court_curriculum: tuple[str, ...] = ()  # SCALE@STEPS,...: train in SCALE x the run's court until STEPS env steps
    # A fall costing less early in training than task.fall_penalty: the learner's batches charge each fall in the
    # replay (old ones too) the stage's penalty instead, exactly; the env and the episode files keep task.fall_penalty.
    fall_penalty_ramp: tuple[str, ...] = ()  # PENALTY@STEPS,...: falls cost PENALTY until STEPS env steps
    # An action range that grows (inline runner; wildwalk.training.action_reach): the policy's actions clipped to
    # +-REACH of the action space (a fraction of each joint's range about walk-ready) until STEPS env steps.
    action_reach_ramp: tuple[str, ...] = ()  # REACH@STEPS,...: REACH in (0, 1], then the whole range
    # Inline runner, simulation (wildwalk.training.lockstep): slower (collection and learning no longer overlap), but
    # two runs of one config and seed compute the same run, so that one seed can compare two settings.
    lockstep: bool = False  # true: rounds of one episode per actor, then the learner's steps: a seed is one run

    def __post_init__(self) -> None:
        from wildwalk.envs import validate_env_name

        validate_env_name(self.env)
        if self.agent not in AGENTS:
            raise ConfigError("agent", self.agent, " | ".join(AGENTS))
        _int_at_least(self, "steps", 1)
        _int_at_least(self, "actors", 1)
        _int_at_least(self, "eval_every_steps", 0)
        _int_at_least(self, "eval_episodes", 1)
        _int_at_least(self, "keep_checkpoints", 0)
        _int_at_least(self, "checkpoint_every_steps", 0)
        if isinstance(self.seed, bool) or not isinstance(self.seed, int):
            raise ConfigError("seed", self.seed, "an integer")
        for name in ("checkpoint_interval_s", "log_every_s"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (v > 0 and math.isfinite(v)):
                raise ConfigError(name, v, "a finite number of seconds > 0")
        if self.init_from is not None and not (isinstance(self.init_from, str) and self.init_from.strip()):
            raise ConfigError("init_from", self.init_from, "a run directory or checkpoint file, or none")
        if not isinstance(self.lockstep, bool):
            raise ConfigError("lockstep", self.lockstep, "true | false")
        court_stages(self.court_curriculum)  # a ConfigError naming the bad stage
        fall_penalty_stages(self.fall_penalty_ramp)
        action_reach_stages(self.action_reach_ramp)


def schedule_stages(name: str, stages: tuple[str, ...], values: str, ok: Any,
                    example: str) -> tuple[tuple[float, int], ...]:
    """A schedule setting (``VALUE@STEPS,...``: VALUE until the run has STEPS env steps, then the next stage, after
    the last the run's own setting) as (value, until_env_steps) pairs, checked: ``ok(value)`` (``values`` says
    which in the error), env steps rising. One format for every schedule, so that each reads the same way."""
    allowed = f"VALUE@STEPS stages with values {values} and rising env steps, e.g. {example} (or none)"
    if isinstance(stages, str) or not isinstance(stages, (tuple, list)):
        raise ConfigError(name, stages, allowed)
    out, last = [], 0
    for stage in stages:
        try:
            value_text, steps_text = str(stage).split("@")
            value, steps = float(value_text), int(float(steps_text))
        except ValueError:
            raise ConfigError(name, stage, allowed) from None
        if not (math.isfinite(value) and ok(value)) or steps <= last:
            raise ConfigError(name, stage, allowed)
        out.append((value, steps))
        last = steps
    return tuple(out)


def court_stages(curriculum: tuple[str, ...]) -> tuple[tuple[float, int], ...]:
    """``train.court_curriculum`` as (scale, until_env_steps) pairs."""
    return schedule_stages("court_curriculum", curriculum, "in (0, 5]", lambda v: 0 < v <= 5, "2@40000,1.5@80000")


def fall_penalty_stages(ramp: tuple[str, ...]) -> tuple[tuple[float, int], ...]:
    """``train.fall_penalty_ramp`` as (penalty, until_env_steps) pairs."""
    return schedule_stages("fall_penalty_ramp", ramp, ">= 0", lambda v: v >= 0, "20@60000,50@90000")


def action_reach_stages(ramp: tuple[str, ...]) -> tuple[tuple[float, int], ...]:
    """``train.action_reach_ramp`` as (reach, until_env_steps) pairs."""
    return schedule_stages("action_reach_ramp", ramp, "in (0, 1]", lambda v: 0 < v <= 1, "0.5@40000,0.75@80000")


def scheduled(stages: tuple[tuple[float, int], ...], env_steps: int, final: float) -> float:
    """A schedule's value at ``env_steps``: the first stage whose env-step bound is not yet reached, else ``final``
    (the run's own setting)."""
    for value, until in stages:
        if env_steps < until:
            return value
    return final


def _int_at_least(obj: Any, name: str, low: int) -> None:
    v = getattr(obj, name)
    if isinstance(v, bool) or not isinstance(v, int) or v < low:
        raise ConfigError(name, v, f"an integer >= {low}")


@dataclasses.dataclass(frozen=True)
class RunConfig:
    """Everything a run is: written to ``RUN/config.json`` at the start, read back by ``--resume`` and eval."""

    train: TrainConfig = dataclasses.field(default_factory=TrainConfig)
    replay: ReplayConfig = dataclasses.field(default_factory=ReplayConfig)
    dmpo: DMPOConfig = dataclasses.field(default_factory=DMPOConfig)
    task: TaskConfig = dataclasses.field(default_factory=TaskConfig)
    sim: Any = dataclasses.field(default_factory=lambda: SimConfig() if SimConfig is not None else None)

    def __post_init__(self) -> None:
        if self.train.fall_penalty_ramp and self.train.env != "op3-court":
            raise ConfigError("train.fall_penalty_ramp", list(self.train.fall_penalty_ramp),
                              "none here: it ramps the OP3 court's task.fall_penalty")
        # train.location / train.context name a place and a context the simulator must know
        if self.sim is not None and self.train.env == "op3-court":
            for name in ("location", "context"):
                value = getattr(self.train, name)
                if value is not None and hasattr(self.sim, name):
                    try:
                        dataclasses.replace(self.sim, **{name: value})
                    except ConfigError as exc:
                        raise ConfigError(f"train.{name}", value, exc.allowed) from None

    # ------------------------------------------------------------------ JSON
    def to_dict(self) -> dict:
        return {
            f.name: (dataclasses.asdict(getattr(self, f.name)) if getattr(self, f.name) is not None else None)
            for f in dataclasses.fields(self)
        }

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=2, sort_keys=True)

    @classmethod
    def from_dict(cls, data: dict) -> RunConfig:
        if not isinstance(data, dict):
            raise ConfigError("<config>", type(data).__name__, "a JSON object with sections " + ", ".join(SECTIONS))
        unknown = set(data) - set(SECTIONS)
        if unknown:
            raise ConfigError(sorted(unknown)[0], "<section>", "sections " + ", ".join(SECTIONS))
        parts = {}
        for name, section_cls in SECTIONS.items():
            if section_cls is None:
                continue
            values = data.get(name) or {}
            if not isinstance(values, dict):
                raise ConfigError(name, values, "a JSON object of fields")
            parts[name] = build_section(name, section_cls, values)
        return cls(**parts)

    @classmethod
    def from_json(cls, text: str) -> RunConfig:
        return cls.from_dict(json.loads(text))

    def save(self, path: str | Path) -> None:
        """Write atomically (temp file, fsync, rename): a crash never leaves a half-written config.json."""
        from wildwalk.replay.durable import atomic_write

        atomic_write(path, (self.to_json() + "\n").encode())

    @classmethod
    def load(cls, path: str | Path) -> RunConfig:
        path = Path(path)
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except json.JSONDecodeError as exc:
            raise ConfigError(str(path), f"line {exc.lineno}", f"valid JSON ({exc.msg})") from exc
        except UnicodeDecodeError as exc:  # a binary or damaged file
            raise ConfigError(str(path), f"byte {exc.start}", "UTF-8 JSON text (the file is binary or damaged)") from exc
        return cls.from_dict(data)

    def replace(self, section: str, **changes: Any) -> RunConfig:
        """A copy with fields of one section changed, coerced and validated like any other input."""
        current = dataclasses.asdict(getattr(self, section))
        current.update(changes)
        return dataclasses.replace(self, **{section: build_section(section, SECTIONS[section], current)})


SECTIONS: dict[str, type | None] = {
    "train": TrainConfig,
    "replay": ReplayConfig,
    "dmpo": DMPOConfig,
    "task": TaskConfig,
    "sim": SimConfig,
}


# ---------------------------------------------------------------------- coercion
def _field_types(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def coerce(section: str, name: str, hint: Any, value: Any) -> Any:
    """``value`` (from JSON or a command-line string) as type ``hint``, or a ConfigError naming the field."""
    label = f"{section}.{name}"
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin in (typing.Union, types.UnionType):
        if value is None or (isinstance(value, str) and value.lower() in ("none", "null")):
            if type(None) in args:
                return None
        others = [a for a in args if a is not type(None)]
        for a in others:
            try:
                return coerce(section, name, a, value)
            except ConfigError:
                pass
        raise ConfigError(label, value, " or ".join(getattr(a, "__name__", str(a)) for a in args))
    if origin is tuple:
        if isinstance(value, str) and not value.strip():
            return ()  # an empty flag value: the empty list (e.g. --prior-episodes '' drops the prior data)
        items = value.split(",") if isinstance(value, str) else value
        if not isinstance(items, (list, tuple)):
            raise ConfigError(label, value, "a list (on the command line: comma-separated, e.g. 256,256)")
        item_type = args[0] if args else Any
        return tuple(coerce(section, name, item_type, v.strip() if isinstance(v, str) else v) for v in items)
    if hint is bool:
        if isinstance(value, bool):
            return value
        if isinstance(value, str) and value.lower() in ("true", "1", "yes", "false", "0", "no"):
            return value.lower() in ("true", "1", "yes")
        raise ConfigError(label, value, "true or false")
    if hint is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
        if isinstance(value, float) and value.is_integer():
            return int(value)
        if isinstance(value, str):
            try:
                return int(float(value)) if float(value).is_integer() else int(value)
            except ValueError:
                pass
        raise ConfigError(label, value, "an integer")
    if hint is float:
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            return float(value)
        if isinstance(value, str):
            try:
                return float(value)
            except ValueError:
                pass
        raise ConfigError(label, value, "a number")
    if hint is str:
        if isinstance(value, str):
            return value
        raise ConfigError(label, value, "a string")
    return value  # Any or an unusual type: the part's own validation decides


def build_section(section: str, cls: type, values: dict) -> Any:
    """``cls(**values)`` with each value coerced; the part's own validation errors get the section prefix."""
    hints = _field_types(cls)
    names = [f.name for f in dataclasses.fields(cls) if f.init]
    unknown = [k for k in values if k not in names]
    if unknown:
        raise ConfigError(f"{section}.{unknown[0]}", values[unknown[0]], f"one of the fields {', '.join(names)}")
    kwargs = {k: coerce(section, k, hints[k], v) for k, v in values.items()}
    try:
        return cls(**kwargs)
    except ConfigError as exc:
        field = exc.field if exc.field.startswith(f"{section}.") else f"{section}.{exc.field}"
        raise ConfigError(field, exc.value, exc.allowed) from None


# ---------------------------------------------------------------------- command line
# Flags that the design's contract names keep their short names; every other field gets --<field> when the name is
# unique across sections and --<section>-<field> otherwise.
def _flag_names() -> dict[tuple[str, str], str]:
    counts: dict[str, int] = {}
    for cls in SECTIONS.values():
        if cls is not None:
            for f in dataclasses.fields(cls):
                counts[f.name] = counts.get(f.name, 0) + 1
    flags = {}
    for section, cls in SECTIONS.items():
        if cls is None:
            continue
        for f in dataclasses.fields(cls):
            own = section in ("train", "replay") or counts[f.name] == 1
            prefix = "" if own and section not in ("task", "sim") else f"{section}-"
            flags[(section, f.name)] = "--" + prefix + f.name.replace("_", "-")
    return flags


def _field_comments(cls: type) -> dict[str, str]:
    """The ``# comment`` after each field in a config class's source: the help text of its flag, so the defaults'
    explanations live in one place (the dataclass) and --help cannot drift from them."""
    import inspect
    import re

    try:
        source = inspect.getsource(cls)
    except (OSError, TypeError):
        return {}
    pattern = re.compile(r"^\s+(\w+)\s*:[^#=]+=[^#]*#\s*(.+?)\s*$")
    return {m.group(1): m.group(2) for line in source.splitlines() if (m := pattern.match(line))}


def add_config_arguments(parser: argparse.ArgumentParser, presets: dict[str, dict] | None = None) -> None:
    """One flag per config field, defaulting to "not given" so a config file or a resumed run's config.json keeps
    its values unless a flag overrides them. ``presets`` (name -> sections, :mod:`wildwalk.presets`) add to each
    help what a preset sets instead of the default, so ``--help`` tells what a run will really get."""
    flags = _flag_names()
    for section, cls in SECTIONS.items():
        if cls is None:
            continue
        group = parser.add_argument_group(f"{section} settings")
        defaults = cls()
        comments = _field_comments(cls)
        for f in dataclasses.fields(cls):
            flag = flags[(section, f.name)]
            group.add_argument(
                flag,
                dest=f"cfg__{section}__{f.name}",
                default=argparse.SUPPRESS,
                action="append" if f.metadata.get("repeatable") else "store",  # joined by overrides_from_args
                metavar=f.name.upper(),
                help=(comments.get(f.name, "") + f" (default: {getattr(defaults, f.name)!r}"
                      + _preset_note(presets, section, f.name) + ")").strip().replace("%", "%%"),
            )


def _preset_note(presets: dict[str, dict] | None, section: str, name: str) -> str:
    """"; preset blind, pose: 0.1" for the presets that set this field (the same value listed once)."""
    if (section, name) == ("train", "agent"):  # each preset names its own agent: nothing to tell
        return ""
    by_value: dict[str, list[str]] = {}
    for preset, sections in (presets or {}).items():
        if name in sections.get(section, {}):
            value = sections[section][name]
            # a list of strings is what the flag takes comma-joined (e.g. the reach ramp): show it that way
            shown = ",".join(value) if isinstance(value, list) and all(isinstance(v, str) for v in value) else repr(value)
            by_value.setdefault(shown, []).append(preset)
    return "".join(f"; preset {', '.join(names)}: {value}" for value, names in by_value.items())


def overrides_from_args(args: argparse.Namespace) -> dict[str, dict[str, str]]:
    out: dict[str, dict[str, str]] = {}
    for key, value in vars(args).items():
        if key.startswith("cfg__"):
            _, section, name = key.split("__", 2)
            # a repeatable flag's values, as one comma-separated list (the form a list field's coercion reads)
            out.setdefault(section, {})[name] = ",".join(value) if isinstance(value, list) else value
    return out


def apply_overrides(config: RunConfig, overrides: dict[str, dict[str, Any]]) -> RunConfig:
    for section, changes in overrides.items():
        config = config.replace(section, **changes)
    return config


def evaluation_config(config: RunConfig) -> RunConfig:
    """The run's config as evaluated: on the OP3 court every evaluation episode starts from a random pose (the
    simulator's teleport), whatever reset the run trained with, so that reset-free and teleport runs are judged
    alike and an evaluation episode does not depend on where the previous one ended."""
    if config.train.env != "op3-court":
        return config
    return config.replace("task", reset_mode="teleport")
