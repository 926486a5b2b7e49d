"""Errors a user can act on. The CLI prints their message without a traceback."""


class WildwalkError(Exception):
    """Base class: something the user (a config, a flag, a file) got wrong, with a message that names it."""


class ConfigError(WildwalkError, ValueError):
    """A configuration field has a bad value. The message names the field and the allowed values."""

    def __init__(self, field: str, value: object, allowed: str):
        self.field, self.value, self.allowed = field, value, allowed
        super().__init__(f"config field '{field}' has bad value {value!r}; allowed: {allowed}")
