"""The prior-data and fine-tuning settings: one flag per field (``--prior-episodes`` repeatable, ``''`` for none),
validated with messages that name the field, and a JSON round trip through config.json."""

import argparse
from pathlib import Path

import pytest

from wildwalk.config import RunConfig, add_config_arguments, apply_overrides, overrides_from_args
from wildwalk.errors import ConfigError
from wildwalk.training.prior_data import absolute_paths


def parsed(*argv: str) -> RunConfig:
    parser = argparse.ArgumentParser()
    add_config_arguments(parser)
    return apply_overrides(RunConfig(), overrides_from_args(parser.parse_args(list(argv))))


def test_flags_repeat_clear_and_round_trip(tmp_path):
    config = parsed("--prior-episodes", "runs/a", "--prior-episodes", "runs/b", "--prior-fraction", "0.3",
                    "--prior-capacity-steps", "5000", "--prior-include-eval", "true", "--init-from", "runs/c",
                    "--policy-hidden", "32,32")
    assert config.replay.prior_episodes == ("runs/a", "runs/b") and config.replay.prior_fraction == 0.3
    assert config.replay.prior_capacity_steps == 5000 and config.replay.prior_include_eval is True
    assert config.train.init_from == "runs/c" and config.dmpo.policy_hidden == (32, 32)  # other lists unchanged
    assert RunConfig().replay.prior_episodes == () and RunConfig().train.init_from is None
    config.save(tmp_path / "config.json")
    assert RunConfig.load(tmp_path / "config.json") == config
    cleared = apply_overrides(config, {"replay": {"prior_episodes": ""}})
    assert cleared.replay.prior_episodes == ()

    absolute = absolute_paths(config)  # what config.json records: the data wherever the run is resumed from
    assert absolute.replay.prior_episodes == (str(Path("runs/a").resolve()), str(Path("runs/b").resolve()))
    assert absolute.train.init_from == str(Path("runs/c").resolve())


@pytest.mark.parametrize("section, field, value, allowed", [
    ("replay", "prior_fraction", "0", r"a number in \(0, 1\)"),
    ("replay", "prior_fraction", "1", r"a number in \(0, 1\)"),
    ("replay", "prior_fraction", "half", "a number"),
    ("replay", "prior_capacity_steps", "1", "an integer >= 2"),
    ("replay", "prior_episodes", ["runs/a", " "], "non-empty paths"),
    ("replay", "prior_include_eval", "maybe", "true or false"),
    ("train", "init_from", "", "a run directory or checkpoint file"),
])
def test_bad_values_are_refused_naming_the_field(section, field, value, allowed):
    with pytest.raises(ConfigError, match=rf"'{section}\.{field}' has bad value .*allowed: .*{allowed}"):
        RunConfig().replace(section, **{field: value})
