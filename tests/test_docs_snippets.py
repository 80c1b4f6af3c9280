"""Every code block of README.md and docs/*.md, as written there, in the test suite: a snippet or command that
breaks fails here.

The blocks of a file run in document order in one temporary folder, so that a block can use a file that a
command above it wrote (usage.md: the ``actor.onnx`` its export command writes, which its Python blocks load, as
a comment in them says). Budgets are shrunk, the snippets are not copied:

- each ```python block runs alone, in a process of its own (as a user copies it into a file and runs it: its own
  imports, nothing from the blocks before it), with every SB3 ``learn`` capped at :data:`SNIPPET_BUDGET`
  agent-steps (:data:`CAP_LEARNING` caps ``BaseAlgorithm._setup_learn``, where every SB3 and sb3_mets learner
  reads its budget; an on-policy learner still collects one whole rollout);
- ```bash blocks: every ``python -m sb3_mets.<cli>`` command (and each ``bash scripts/bootstrap.sh`` job, as the
  command it runs) is parsed by that CLI's own parser, so a renamed flag, a flag the CLI does not take or an
  unknown algorithm fails; the quick ones then run with their budgets shrunk by flags appended after the
  snippet's (argparse keeps the last value): :data:`RUN_FLAGS`. A file's first plain ``train`` command (no
  ``-i``, ``--resume`` or ``-optimize``) runs with :data:`TRAIN_FLAGS`; the other trainings, the protocol
  (``experiments``), the benchmarks and ``enjoy``'s GIF (minutes each) are parsed only, and so is a command on
  a ``--model`` under ``experiments/`` (a results page's command on the outputs of the run it reports, which
  the repository does not keep). The repository's ``trained_agents/`` is linked into the blocks' folder, so
  their commands on the committed models run on them (writing nothing there). A ``python -m sb3_mets.plots TOOL``
  command (its flags past TOOL are the RL Zoo script's, which only the script's parser checks) runs as it is on
  them, where the plots extra is installed, and the files its ``--save`` names are written.
"""

from __future__ import annotations

import configparser
import json
import os
import pathlib
import re
import shlex
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]

#: the most agent-steps a snippet's ``learn`` runs
SNIPPET_BUDGET = 256
#: run before a snippet, in its process: every ``learn`` capped at SNIPPET_BUDGET, the budgets asked for appended
#: to ``learn_budgets.json`` in the current folder, one torch thread (the suite's processes share the cores)
CAP_LEARNING = f"""
import json, torch
from stable_baselines3.common.base_class import BaseAlgorithm
torch.set_num_threads(1)
_setup_learn = BaseAlgorithm._setup_learn
def _capped(self, total_timesteps, *args, **kwargs):
    with open("learn_budgets.json", "a") as f:
        f.write(json.dumps(total_timesteps) + "\\n")
    return _setup_learn(self, min(total_timesteps, {SNIPPET_BUDGET}), *args, **kwargs)
BaseAlgorithm._setup_learn = _capped
"""
#: flags appended to a command that is run: the same command with a tiny budget
RUN_FLAGS = {
    "sb3_mets.enjoy": ["--no-render", "--episodes", "1"],
    "sb3_mets.evaluate": ["--episodes", "2", "--out", "snippet_evaluation"],  # nothing written beside the model
    "sb3_mets.export": ["--check", "100"],
    "sb3_mets.demo": ["--episodes", "1"],
}
#: flags appended to the training that is run: one rollout of one env copy (10 env steps), one episode for the
#: evaluation and one for ``--final-eval``
TRAIN_FLAGS = ["-n", "30", "--eval-episodes", "1", "--final-eval", "1", "-params", "n_envs:1", "n_steps:10"]

_FENCE = re.compile(r"^```(\w*)\n(.*?)^```", re.M | re.S)
_OPTIONAL = re.compile(r"\[(--?[^\]]*)\]")  # "[--env-kwargs gcla:True]": an optional part, checked as well


def code_blocks(path: pathlib.Path) -> list[tuple[str, str, int]]:
    """(language, code, line number) of each fenced block of a Markdown file, in order."""
    text = path.read_text()
    return [(m.group(1), m.group(2), text.count("\n", 0, m.start()) + 2) for m in _FENCE.finditer(text)]


def shell_commands(code: str) -> list[list[str]]:
    """A bash block's commands as argument lists (continuation lines joined, comments dropped)."""
    out = []
    for line in code.replace("\\\n", " ").splitlines():
        words = shlex.split(_OPTIONAL.sub(r"\1", line), comments=True)
        if words:
            out.append(words)
    return out


def sb3_mets_command(words: list[str]) -> tuple[str, list[str]] | None:
    """(module, arguments) of a ``python -m sb3_mets...`` or ``bash scripts/bootstrap.sh JOB`` command, else None."""
    if words[:2] == ["bash", "scripts/bootstrap.sh"]:
        return _bootstrap_job(words[2], words[3:])
    for i, word in enumerate(words[:-2]):
        if word.endswith("python") and words[i + 1] == "-m" and words[i + 2].startswith("sb3_mets"):
            return words[i + 2], words[i + 3 :]
    return None


def _bootstrap_job(job: str, extra: list[str]) -> tuple[str, list[str]] | None:
    """The command a bootstrap.sh job runs (its ``JOB) exec "$py" -m MODULE ARGS "$@"`` line) with ``extra``."""
    script = (ROOT / "scripts" / "bootstrap.sh").read_text()
    assert re.search(rf"^case \"\$job\" in [\w|]*\b{job}\b", script, re.M), f"bootstrap.sh has no job {job!r}"
    match = re.search(rf"^\s*{job}\) exec \"\$py\" -m (sb3_mets\S*) ?(.*?)\"\$@\"", script, re.M)
    return None if match is None else (match.group(1), shlex.split(match.group(2)) + extra)


def parser_of(module: str):
    from sb3_mets import benchmark, demo, enjoy, evaluate, export, plots, train
    from sb3_mets.experiments import __main__ as experiments

    parsers = {
        "sb3_mets.train": train.build_parser,
        "sb3_mets.enjoy": enjoy.build_parser,
        "sb3_mets.evaluate": evaluate.build_parser,
        "sb3_mets.export": export.build_parser,
        "sb3_mets.demo": demo.build_parser,
        "sb3_mets.benchmark": benchmark.build_parser,
        "sb3_mets.experiments": experiments.build_parser,
        "sb3_mets.plots": plots.build_parser,
    }
    assert module in parsers, f"python -m {module}: no such sb3_mets CLI; allowed: {', '.join(parsers)}"
    return parsers[module]()


def check_command(module: str, argv: list[str]):
    """The parsed flags of ``python -m module argv``; fails on a flag or a value the CLI does not take."""
    from sb3_mets.algos import ALGOS, PLANNERS
    from sb3_mets.envs import VEC_ENV_KINDS

    try:
        if module == "sb3_mets.plots":  # past TOOL, the Zoo script's flags: its own parser checks them when run
            args = parser_of(module).parse_known_args(argv)[0]
        else:
            args = parser_of(module).parse_args(argv)
    except SystemExit as err:
        pytest.fail(f"python -m {module} {shlex.join(argv)}: its parser refuses it (exit {err.code})")
    names = [*ALGOS, *PLANNERS]
    for key in ("algo", "algos", "planners"):
        value = getattr(args, key, None) or []
        for name in [value] if isinstance(value, str) else value:
            assert name in names, f"python -m {module} {shlex.join(argv)}: {name!r} is not a registered algorithm"
    if module == "sb3_mets.train":
        from sb3_mets.train import _problem

        assert args.vec_env in VEC_ENV_KINDS
        problem = None if args.resume else _problem(args)  # --resume: the run's own flags, read when it runs
        assert problem is None or problem.startswith("-i "), f"python -m {module} {shlex.join(argv)}: {problem}"
    return args


def run_command(module: str, argv: list[str], trained: set[str]) -> None:
    """Run a quick command with its budget shrunk (see the module docstring); parse the others only."""
    import importlib
    import importlib.util

    check_command(module, argv)
    if module == "sb3_mets.train":
        if {"-i", "--trained-agent", "--resume", "-optimize", "--optimize-hyperparameters"} & set(argv) or trained:
            return
        trained.add(module)
        argv = argv + TRAIN_FLAGS
    elif module in RUN_FLAGS:
        model = argv[argv.index("--model") + 1] if "--model" in argv[:-1] else None
        if model is not None and model.startswith("experiments/"):  # git-ignored run outputs: parsed only
            return
        argv = argv + RUN_FLAGS[module]
    elif module == "sb3_mets.plots":
        if importlib.util.find_spec("seaborn") is None or not pathlib.Path("trained_agents").is_dir():
            return
        rc = importlib.import_module(module).main(argv)
        assert rc == 0, f"python -m {module} {shlex.join(argv)} exited {rc}"
        args = parser_of(module).parse_known_args(argv)[0]
        assert args.save is None or list(pathlib.Path().glob(f"{pathlib.Path(args.save).stem}*")), args.save
        return
    else:
        return
    rc = importlib.import_module(module).main(argv)
    assert rc == 0, f"python -m {module} {shlex.join(argv)} exited {rc}"


def check_pip_extras(words: list[str]) -> None:
    """``pip install ... '.[X]'`` / ``'sb3_mets[X]'``: extra X exists in setup.cfg."""
    config = configparser.ConfigParser()
    config.read(ROOT / "setup.cfg")
    extras = set(config["options.extras_require"])
    for word in words:
        for extra in re.findall(r"^(?:\.|sb3_mets)\[(\w+)\]$", word):
            assert extra in extras, f"{shlex.join(words)}: no extra {extra!r}; setup.cfg has {sorted(extras)}"


@pytest.fixture
def one_torch_thread():
    """One torch thread, as the CLIs' workers use: the suite's processes share the cores."""
    import torch as th

    threads = th.get_num_threads()
    th.set_num_threads(1)
    yield
    th.set_num_threads(threads)


def run_snippet(code: str, name: str) -> None:
    """One Python block alone, in a new process in the current folder, its ``learn`` capped (:data:`CAP_LEARNING`)."""
    path = pathlib.Path(f"{name}.py")
    path.write_text(code)
    runner = f"{CAP_LEARNING}\nimport runpy\nrunpy.run_path({str(path)!r}, run_name='__main__')\n"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")]))}
    proc = subprocess.run([sys.executable, "-c", runner], capture_output=True, text=True, timeout=900, env=env)
    assert proc.returncode == 0, f"{name}, run alone:\n{proc.stderr[-3000:]}"


@pytest.mark.slow
@pytest.mark.parametrize("doc", DOCS, ids=[p.name for p in DOCS])
def test_code_blocks_run(doc, tmp_path, monkeypatch, one_torch_thread):
    monkeypatch.chdir(tmp_path)
    if (ROOT / "trained_agents").is_dir():  # the committed models, which the results pages' commands fly
        (tmp_path / "trained_agents").symlink_to(ROOT / "trained_agents", target_is_directory=True)
    trained: set[str] = set()
    for language, code, line in code_blocks(doc):
        if language == "python":
            run_snippet(code, f"{doc.stem}_line{line}")
        elif language == "bash":
            for words in shell_commands(code):
                check_pip_extras(words)
                command = sb3_mets_command(words)
                if command is not None:
                    run_command(*command, trained)
    budgets = pathlib.Path("learn_budgets.json")
    asked = {json.loads(line) for line in budgets.read_text().splitlines()} if budgets.is_file() else set()
    if doc.name in ("README.md", "usage.md"):  # their snippets' budgets reached learn, and were capped there
        assert {"README.md": {60_000}, "usage.md": {60_000, 20_000}}[doc.name] <= asked


def test_the_blocks_are_found():
    """The harness sees the README's blocks (a fence it missed would go untested)."""
    readme, usage = code_blocks(ROOT / "README.md"), code_blocks(ROOT / "docs" / "usage.md")
    python = [code for language, code, _ in usage if language == "python"]
    assert len(python) == 7 and "OnnxActor" in python[0] and "make_vec_env(8" in python[2]
    assert [code for language, code, _ in readme if language == "python"][0].startswith("from sb3_mets import ETSMAPPO")
    blocks = readme + usage
    commands = [sb3_mets_command(w) for language, code, _ in blocks if language == "bash" for w in shell_commands(code)]
    modules = {c[0] for c in commands if c}
    assert {"sb3_mets.train", "sb3_mets.enjoy", "sb3_mets.evaluate", "sb3_mets.export", "sb3_mets.experiments"} <= modules
    assert {language for language, _, _ in blocks} == {"python", "bash"}  # no block in a language left unchecked
    # the bootstrap job is read as the command it runs, with the snippet's flags after the script's
    assert sb3_mets_command(["bash", "scripts/bootstrap.sh", "train", "-n", "600000"])[1][-2:] == ["-n", "600000"]
    # an optional part in brackets is checked too
    assert shell_commands("python -m sb3_mets.evaluate --episodes 20 [--env-kwargs gcla:True]")[0][-2:] == [
        "--env-kwargs",
        "gcla:True",
    ]


@pytest.mark.parametrize(
    "module, argv",
    [
        ("sb3_mets.export", ["--algo", "ets_mappo", "--episodes", "3"]),  # a flag export does not take
        ("sb3_mets.train", ["--algo", "ets_mappo", "--vec-env", "dummy"]),  # rl_zoo3's VecEnv kinds are not ours
        ("sb3_mets.train", ["--algo", "ppo"]),  # not an sb3_mets algorithm
        ("sb3_mets.train", ["--budget", "5"]),  # experiments' flag, not train's
        ("sb3_mets.experiments", ["paper", "--algos", "mappo", "dqn"]),
        ("sb3_mets.plot", []),  # no such CLI
    ],
)
def test_a_wrong_command_fails(module, argv):
    with pytest.raises((pytest.fail.Exception, AssertionError)):
        check_command(module, argv)
