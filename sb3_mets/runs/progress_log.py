"""SB3 logger outputs for runs that are resumed: ``progress.csv`` continued, not replaced."""

from __future__ import annotations

import os

from stable_baselines3.common.logger import CSVOutputFormat

__all__ = ["ContinuedCSVOutputFormat"]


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
