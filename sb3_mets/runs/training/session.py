"""What runs around a training's ``learn``: SB3's logger with ``progress.csv`` (continued, not replaced, when
the run is resumed), a model whose ``learn`` continues its count, and the signals that stop it."""

from __future__ import annotations

import contextlib
import os
import signal
from collections.abc import Iterator

from stable_baselines3.common.logger import CSVOutputFormat, Logger, make_output_format
from stable_baselines3.common.utils import configure_logger

__all__ = ["ContinuedCSVOutputFormat", "Continuing", "run_logger", "stops"]


class ContinuedCSVOutputFormat(CSVOutputFormat):
    """SB3's CSV output on an existing ``progress.csv``: its header is kept and new rows go after the old ones.

    Opened read-write at the start (not in append mode) because SB3 rewrites the file from the top when a new
    column appears; writes otherwise go to the end.
    """

    def __init__(self, filename: str) -> None:
        if not os.path.isfile(filename) or os.path.getsize(filename) == 0:
            super().__init__(filename)
            return
        self.file = open(filename, "r+")  # noqa: SIM115 - kept open for the run, closed by close()
        header = self.file.readline().strip()
        self.keys = header.split(",") if header else []
        self.separator = ","
        self.quotechar = '"'
        self.file.seek(0, os.SEEK_END)


def run_logger(model, run_folder: str, name: str, verbose: int, resume: bool) -> Logger:
    """SB3's logger as ``learn`` would set it up (stdout, and TensorBoard where the model has a folder), plus
    ``progress.csv`` in the run folder: continued, not replaced, when the run is resumed."""
    logger = configure_logger(verbose, model.tensorboard_log, name.upper(), reset_num_timesteps=not resume)
    path = os.path.join(run_folder, "progress.csv")
    logger.output_formats.append(ContinuedCSVOutputFormat(path) if resume else make_output_format("csv", run_folder))
    return logger


class Continuing:
    """A model whose ``learn`` continues its timestep count, for a caller that calls ``model.learn(n)`` (rl_zoo3's
    ``ExperimentManager.learn``), which starts it again, and with it the schedules and the logs' x axis."""

    def __init__(self, model) -> None:
        self._model = model

    def __getattr__(self, name: str):
        return getattr(self._model, name)

    def learn(self, *args, **kwargs):
        return self._model.learn(*args, reset_num_timesteps=False, **kwargs)


@contextlib.contextmanager
def stops() -> Iterator[list[int]]:
    """Ctrl-C (SIGINT, unless the process ignores it) and SIGTERM, while inside, each raise KeyboardInterrupt (so
    that the training stops and the model is saved, as rl_zoo3 does on Ctrl-C) and are noted in the yielded list:
    a caller tells a stopped training from a finished one after rl_zoo3's ``learn``, which swallows the
    KeyboardInterrupt."""
    seen: list[int] = []

    def note(signum, frame):
        seen.append(signum)
        raise KeyboardInterrupt

    ignored = signal.getsignal(signal.SIGINT) is signal.SIG_IGN  # e.g. a shell's background job: stays ignored
    caught = (signal.SIGTERM,) if ignored else (signal.SIGINT, signal.SIGTERM)
    previous = {sig: signal.signal(sig, note) for sig in caught}
    try:
        yield seen
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
