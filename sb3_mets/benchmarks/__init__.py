"""The benchmarks behind ``python -m sb3_mets.benchmark`` (docs/usage.md, "Benchmarks"; the figures:
docs/PERFORMANCE.md), one module each: :mod:`~sb3_mets.benchmarks.env` (env and VecEnv speed, memory through
:mod:`~sb3_mets.benchmarks.memory_probe`), :mod:`~sb3_mets.benchmarks.train` (``learn()``'s speed, alone and
beside a busy process), :mod:`~sb3_mets.benchmarks.latency` (decision times), :mod:`~sb3_mets.benchmarks.soak`
(memory over many episodes), :mod:`~sb3_mets.benchmarks.grid` (the Ray grid), and what they share,
:mod:`~sb3_mets.benchmarks.measure` (the machine's facts, a loaded actor's decision time, also read by the
protocols). This package imports nothing itself, so that the memory probe runs on the env layer alone.
"""
