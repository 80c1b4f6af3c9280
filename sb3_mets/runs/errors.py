"""The runs library's one error type."""

from __future__ import annotations

__all__ = ["RunError"]


class RunError(Exception):
    """An expected error in what a run was given: an unknown algorithm, a missing, wrong or unreadable model or run
    file. Its message names what was wrong and what is allowed; the CLIs print it as one ``error:`` line."""
