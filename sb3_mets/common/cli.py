"""Command-line helpers shared by the ``python -m sb3_mets.<tool>`` entry points."""

from __future__ import annotations

import argparse
from typing import Any

import yaml

__all__ = ["StoreDict", "parse_env_kwargs", "CLIError"]


class CLIError(Exception):
    """An expected user error: the CLI prints its message (no traceback) and exits non-zero."""


def _parse_value(text: str) -> Any:
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as err:
        raise CLIError(f"cannot read the value {text!r}: {err}") from err


def parse_env_kwargs(items: list[str] | None) -> dict[str, Any]:
    """RL-Zoo style ``key:value`` pairs, values read as YAML: ``gcla:True grid_size:[30,30] max_steps:100``."""
    out: dict[str, Any] = {}
    for item in items or []:
        if ":" not in item:
            raise CLIError(f"--env-kwargs item {item!r} is invalid; allowed: key:value, e.g. max_steps:100.")
        key, value = item.split(":", 1)
        out[key.strip()] = _parse_value(value)
    return out


class StoreDict(argparse.Action):
    """argparse action that turns ``key:value`` items into a dict (as the RL Zoo's ``StoreDict``)."""

    def __call__(self, parser, namespace, values, option_string=None):
        try:
            setattr(namespace, self.dest, parse_env_kwargs(values))
        except CLIError as err:
            parser.error(str(err))
