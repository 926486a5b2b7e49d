"""The run configuration: JSON round trip, flags for every setting, and bad values refused naming the field."""

import argparse
import json
from pathlib import Path

import pytest

from wildwalk.config import RunConfig, add_config_arguments, apply_overrides, overrides_from_args
from wildwalk.errors import ConfigError


def parse(*argv):
    parser = argparse.ArgumentParser()
    add_config_arguments(parser)
    return apply_overrides(RunConfig(), overrides_from_args(parser.parse_args(list(argv))))


def test_json_round_trip(tmp_path):
    config = parse("--steps", "1234", "--policy-hidden", "64,64", "--sgd-per-env-step", "0.5", "--location", "lab")
    config.save(tmp_path / "config.json")
    assert RunConfig.load(tmp_path / "config.json") == config
    data = json.loads((tmp_path / "config.json").read_text())
    assert data["train"]["steps"] == 1234 and data["dmpo"]["policy_hidden"] == [64, 64]


def test_every_setting_has_a_flag_and_contract_flags_are_short():
    parser = argparse.ArgumentParser()
    add_config_arguments(parser)
    flags = {s for a in parser._actions for s in a.option_strings}
    for flag in ("--agent", "--env", "--steps", "--seed", "--location", "--sgd-per-env-step", "--actors",
                 "--batch-size", "--n-step", "--capacity-steps", "--task-w-velocity"):
        assert flag in flags
    config = RunConfig()
    n_fields = sum(len(v) for v in config.to_dict().values() if v)
    assert len([a for a in parser._actions if a.dest.startswith("cfg__")]) == n_fields


@pytest.mark.parametrize("argv, field", [
    (("--agent", "walker"), "train.agent"),
    (("--env", "pendulum"), "train.env"),
    (("--steps", "many"), "train.steps"),
    (("--sgd-per-env-step", "0"), "replay.sgd_per_env_step"),
    (("--batch-size", "-3"), "dmpo.batch_size"),
    (("--discount", "1.5"), "dmpo.discount"),
    (("--actors-wait", "maybe"), "replay.actors_wait"),
    (("--task-reset-mode", "fly"), "task.reset_mode"),
])
def test_bad_flag_value_names_field_and_allowed(argv, field):
    with pytest.raises(ConfigError) as err:
        parse(*argv)
    assert err.value.field == field and err.value.allowed
    assert field in str(err.value)


def test_bad_config_file_names_field(tmp_path):
    path = tmp_path / "config.json"
    path.write_text(json.dumps({"replay": {"capacity_steps": 1}}))
    with pytest.raises(ConfigError, match="replay.capacity_steps"):
        RunConfig.load(path)
    path.write_text(json.dumps({"dmpo": {"learning_rate": 1e-3}}))
    with pytest.raises(ConfigError, match="dmpo.learning_rate") as err:
        RunConfig.load(path)
    assert "policy_learning_rate" in err.value.allowed
    path.write_text("{not json")
    with pytest.raises(ConfigError, match="JSON"):
        RunConfig.load(path)


def test_cli_prints_error_without_traceback(capsys):
    from wildwalk.cli import main

    assert main(["train", "--agent", "walker", "--run-dir", "/nonexistent/never-created"]) == 2
    err = capsys.readouterr().err
    assert "train.agent" in err and "vision | pose | blind" in err and "Traceback" not in err


def test_train_command_precedence_defaults_file_flags(tmp_path):
    import argparse as ap

    from wildwalk.commands import train

    path = tmp_path / "mine.json"
    path.write_text(json.dumps({"train": {"steps": 5000, "seed": 7}, "dmpo": {"batch_size": 64}}))
    parser = ap.ArgumentParser()
    train.add_arguments(parser)
    config = train.resolve_config(parser.parse_args(["--config", str(path), "--seed", "3"]))
    assert (config.train.steps, config.train.seed, config.dmpo.batch_size) == (5000, 3, 64)
    assert config.replay == RunConfig().replay


@pytest.mark.parametrize("preset", sorted((Path(__file__).resolve().parents[2] / "experiments").glob("*.json")),
                         ids=lambda p: p.name)
def test_every_shipped_preset_loads(preset):
    """A preset with a misspelt or retired field would fail only when someone starts a long run with it."""
    config, data = RunConfig.load(preset), json.loads(preset.read_text())
    for section, fields in data.items():  # every field the preset sets is the value the run gets
        for name, value in fields.items():
            got = getattr(getattr(config, section), name)
            assert (list(got) if isinstance(got, tuple) else got) == value, f"{section}.{name}"


def _resolve(*argv):
    import argparse as ap

    from wildwalk.commands import train

    parser = ap.ArgumentParser()
    train.add_arguments(parser)
    return train.resolve_config(parser.parse_args(list(argv)))


@pytest.mark.parametrize("agent", ["blind", "pose", "vision"])
def test_an_op3_run_without_config_starts_from_its_agents_reset_free_preset(agent):
    """`wildwalk train --agent X` is the best measured reset-free recipe, not the paper's settings, which never
    produced a reset-free walker; a flag still overrides any of it."""
    from wildwalk.presets import preset

    config = _resolve("--agent", agent)
    assert config == RunConfig.from_dict(preset(agent))
    paper = RunConfig()
    assert config.task.reset_mode == "standup" and config.task.reset_turn == "random"  # reset-free, nothing privileged
    assert config.task.clock_period_s == 0.6 != paper.task.clock_period_s
    assert config.replay.actors_wait and config.replay.sgd_per_env_step >= 0.5 > paper.replay.sgd_per_env_step
    assert (config.dmpo.init_policy_std, config.dmpo.epsilon_mean) == (0.1, 0.0625) != (
        paper.dmpo.init_policy_std, paper.dmpo.epsilon_mean)
    assert config.dmpo.mirror_probability == 0.5 and config.train.checkpoint_every_steps == 10_000
    assert (config.dmpo.image_shift > 0) == (agent == "vision")
    # the blind agent restarts walking away from the wall it fell at, on a rhythm that walks with zero actions
    blind = agent == "blind"
    assert (config.task.turn_min_deg >= 150, config.task.gait_swing > 0, config.dmpo.num_critics == 2,
            bool(config.train.action_reach_ramp)) == (blind,) * 4
    changed = _resolve("--agent", agent, "--sgd-per-env-step", "2", "--init-policy-std", "0.15")
    assert (changed.replay.sgd_per_env_step, changed.dmpo.init_policy_std) == (2.0, 0.15)
    assert changed.task == config.task


def test_a_config_file_replaces_the_preset_and_paper_json_is_the_papers_settings():
    root = Path(__file__).resolve().parents[2]
    assert _resolve("--config", str(root / "experiments" / "paper.json")) == RunConfig()
    blind = _resolve("--config", str(root / "experiments" / "paper.json"), "--agent", "blind")
    assert blind.train.agent == "blind" and blind.dmpo == RunConfig().dmpo and blind.replay == RunConfig().replay


def test_a_gymnasium_task_keeps_the_general_learners_defaults():
    config = _resolve("--env", "gym:Pendulum-v1")
    assert (config.dmpo, config.replay) == (RunConfig().dmpo, RunConfig().replay)


def test_a_resumed_run_keeps_its_own_settings_not_the_preset(tmp_path):
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    _resolve("--config", str(Path(__file__).resolve().parents[2] / "experiments" / "paper.json"),
             "--agent", "blind").save(run_dir / "config.json")
    resumed = _resolve("--run-dir", str(run_dir), "--resume", "--agent", "blind")
    assert resumed.dmpo == RunConfig().dmpo and resumed.task.clock_period_s == RunConfig().task.clock_period_s == 0


def test_train_help_tells_what_the_presets_set_instead_of_the_default():
    import argparse as ap

    from wildwalk.commands import train

    parser = ap.ArgumentParser()
    train.add_arguments(parser)
    helps = {a.option_strings[0]: a.help for a in parser._actions if a.option_strings}
    assert "default: 0.5; preset blind, pose, vision: 0.1" in helps["--init-policy-std"]
    assert "preset blind, pose: 1.0; preset vision: 0.5" in helps["--sgd-per-env-step"]
    assert "preset" not in helps["--batch-size"] and "preset" not in helps["--agent"]  # no preset changes them
