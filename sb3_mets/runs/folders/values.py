"""Values given as text: RL-Zoo ``key:value`` items (``--env-kwargs``, ``-params``) and a Zoo config's
``policy_kwargs`` strings, read as literals, never with ``eval`` (the RL Zoo's readers ``eval`` them)."""

from __future__ import annotations

import ast
from typing import Any

import yaml

from sb3_mets.runs.errors import RunError

__all__ = ["parse_env_kwargs", "parse_policy_kwargs"]


def _parse_value(text: str) -> Any:
    """A Python literal (``(20, 20)``, ``True``, ``5e-4``, as the RL Zoo reads values, but without its
    ``eval``), else YAML (``lin_5e-4``, ``dict(net_arch=[64])`` and other words stay strings)."""
    try:
        return ast.literal_eval(text)
    except (ValueError, SyntaxError):
        pass
    if text.lstrip().startswith("dict("):  # ``dict(key=literal, ...)``: the string, for the key's reader
        return text
    try:
        value = yaml.safe_load(text)
    except yaml.YAMLError as err:
        raise RunError(f"cannot read the value {text!r}: {err}") from err
    if isinstance(value, (dict, list)) and not text.lstrip().startswith(("{", "[")):
        # a ": " inside the text (``dict(extractor={'pool': 1})``) is no YAML mapping: the string, for the key's reader
        return text
    return value


def parse_env_kwargs(items: list[str] | None) -> dict[str, Any]:
    """RL-Zoo style ``key:value`` pairs (values: Python literals, else YAML): ``gcla:True grid_size:[30,30]``."""
    out: dict[str, Any] = {}
    for item in items or []:
        if ":" not in item:
            raise RunError(f"--env-kwargs item {item!r} is invalid; allowed: key:value, e.g. max_steps:100.")
        key, value = item.split(":", 1)
        out[key.strip()] = _parse_value(value)
    return out


def parse_policy_kwargs(text: str, name: str = "policy_kwargs") -> dict[str, Any]:
    """A Zoo config's ``policy_kwargs`` string (``"dict(net_arch=[64, 64])"`` or ``"{'net_arch': [64, 64]}"``) read
    without ``eval``: keyword values must be Python literals (numbers, strings, lists, tuples, dicts). ``name``:
    the key the string was given for (``env_kwargs`` in ``-params``), for the error message."""
    try:
        node = ast.parse(text.strip(), mode="eval").body
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "dict" and not node.args:
            if any(k.arg is None for k in node.keywords):
                raise ValueError("** in dict()")
            return {k.arg: ast.literal_eval(k.value) for k in node.keywords}
        value = ast.literal_eval(node)
    except (SyntaxError, ValueError) as err:
        raise RunError(
            f"{name} {text!r} cannot be read ({err}); allowed: dict(key=literal, ...) or a mapping of literals."
        ) from err
    if not isinstance(value, dict):
        raise RunError(f"{name} {text!r} is not a mapping; allowed: dict(key=literal, ...) or a mapping of literals.")
    return value
