"""The torch threads a training, an experiment's worker and a benchmark use (``--num-threads``)."""

from __future__ import annotations

__all__ = ["TORCH_THREADS", "set_torch_threads"]

#: torch threads of a training, an experiment's worker and a benchmark unless asked otherwise. These networks are
#: small: on 2 cores a second thread gains about a tenth when the machine is quiet, and torch's waiting threads spin
#: when another process is busy, which costs most of the speed (docs/PERFORMANCE.md, "A busy machine")
TORCH_THREADS = 1


def set_torch_threads(threads: int) -> int:
    """``torch.set_num_threads(threads)`` for ``threads`` >= 1; torch's own default (one per core) for 0 or less.
    Returns the threads torch uses."""
    import torch

    if threads > 0:
        torch.set_num_threads(threads)
    return torch.get_num_threads()
