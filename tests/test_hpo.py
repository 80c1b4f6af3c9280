"""Hyperparameter search on Optuna storage: search spaces, shared studies, pruning reports, --trial-id."""

from __future__ import annotations

import glob
import os
import shutil
import socket
import subprocess
import sys

import optuna
import pytest

from sb3_mets.algos import ALGO_ENV_KWARGS, ALGOS
from sb3_mets.envs import build_vec_env
from sb3_mets.hpo import CONVERTERS, SAMPLERS

SEARCH = ["-n", "900", "--n-evaluations", "2", "--eval-episodes", "1", "--sampler", "random", "--pruner", "median"]
SEARCH += ["-params", "n_envs:2", "n_steps:50", "batch_size:300", "-f", "logs"]


def _search(cwd, storage, study, *extra, wait=True):
    cmd = [sys.executable, "-m", "sb3_mets.train", "--algo", "mappo", "-optimize", "--storage", storage]
    cmd += ["--study-name", study, *SEARCH, *extra]
    proc = subprocess.Popen(cmd, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    if not wait:
        return proc
    out, err = proc.communicate(timeout=900)
    assert proc.returncode == 0, err[-3000:]
    return out


def _check_shared_study(study, n):
    trials = study.get_trials()
    states = {t.state for t in trials}
    assert states <= {optuna.trial.TrialState.COMPLETE, optuna.trial.TrialState.PRUNED}  # none lost (failed, hanging)
    assert sorted(t.number for t in trials) == list(range(len(trials)))  # none run twice
    assert n <= len(trials) <= n + 1  # MaxTrialsCallback counts running trials; two workers may overlap by one
    for t in trials:
        if t.state is optuna.trial.TrialState.COMPLETE:
            assert len(t.intermediate_values) >= 2  # every evaluation reported to the pruner (a rollout may overrun -n)


@pytest.mark.parametrize("algo", sorted(ALGOS))
def test_every_search_space_builds_its_algorithm(algo):
    study = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=0))
    for _ in range(3):
        trial = study.ask()
        hp = SAMPLERS[algo](trial, 9, 2, {})
        venv = build_vec_env(2, seed=0, max_steps=10, agent_id=True, **ALGO_ENV_KWARGS[algo])
        policy = "MAPPOPolicy" if "mappo" in algo else ALGOS[algo].policy_aliases and next(iter(ALGOS[algo].policy_aliases))
        model = ALGOS[algo](policy, venv, seed=0, **hp)
        assert model.learning_rate == hp["learning_rate"]


MAPPO_PARAMS = {
    "learning_rate": 3e-4,
    "critic_learning_rate": 1e-3,
    "n_steps": 200,
    "n_epochs": 5,
    "clip_range": 0.2,
    "ent_coef": 0.01,
    "gae_lambda": 0.95,
    "chunk_length": 10,
}
#: the independent PPOs' space: MAPPO's without the critic's own learning rate and the BPTT chunk
PPO_PARAMS = {k: v for k, v in MAPPO_PARAMS.items() if k not in ("critic_learning_rate", "chunk_length")}
Q_PARAMS = {
    "learning_rate": 5e-4,
    "batch_size": 128,
    "target_update_interval": 200,
    "exploration_fraction": 0.2,
    "exploration_final_eps": 0.05,
    "train_freq": 4,
}
MADDPG_PARAMS = {
    "learning_rate": 1e-3,
    "critic_lr_scale": 2.0,
    "batch_size": 256,
    "tau": 0.01,
    "gumbel_temperature": 1.0,
    "train_freq": 2,
}


@pytest.mark.parametrize(
    "algo, params, expected",
    [
        ("mappo", MAPPO_PARAMS, MAPPO_PARAMS),
        ("gcla_mappo", MAPPO_PARAMS, MAPPO_PARAMS),
        (
            "ets_mappo",
            {**MAPPO_PARAMS, "conv_lstm_channels": 8, "sigma0": 0.5},
            {
                **MAPPO_PARAMS,
                "policy_kwargs": {"net_arch": [64, 64], "critic_extractor_kwargs": {"hidden_channels": (8, 8), "sigma0": 0.5}},
            },
        ),
        (
            "stee_mappo",
            {**MAPPO_PARAMS, "conv_lstm_channels": 16, "sigma0": 0.1},
            {
                **MAPPO_PARAMS,
                "policy_kwargs": {
                    "net_arch": [64, 64],
                    "critic_extractor_kwargs": {"hidden_channels": (16, 16), "sigma0": 0.1},
                },
            },
        ),
        ("qmix", Q_PARAMS, Q_PARAMS),
        ("iql", Q_PARAMS, Q_PARAMS),
        ("ippo", PPO_PARAMS, PPO_PARAMS),
        ("ippo_lstm", PPO_PARAMS, PPO_PARAMS),
        ("ippo_masked", PPO_PARAMS, PPO_PARAMS),
        (
            "maddpg",
            MADDPG_PARAMS,
            {
                "learning_rate": 1e-3,
                "batch_size": 256,
                "tau": 0.01,
                "gumbel_temperature": 1.0,
                "train_freq": 2,
                "policy_kwargs": {"net_arch": [64, 64], "critic_lr_scale": 2.0},
            },
        ),
    ],
)
def test_sampler_turns_fixed_trial_params_into_hyperparameters(algo, params, expected):
    assert SAMPLERS[algo](optuna.trial.FixedTrial(params), 9, 2, {}) == expected
    assert CONVERTERS[algo](params) == expected  # --trial-id: a stored trial's params give the same


def test_sampler_asks_only_its_space():
    with pytest.raises(ValueError):  # FixedTrial refuses a value outside the suggested range
        SAMPLERS["mappo"](optuna.trial.FixedTrial({**MAPPO_PARAMS, "n_steps": 123}), 9, 2, {})
    with pytest.raises(ValueError):  # a parameter the space needs and the trial lacks
        SAMPLERS["qmix"](optuna.trial.FixedTrial({k: v for k, v in Q_PARAMS.items() if k != "train_freq"}), 9, 2, {})


@pytest.mark.slow
def test_two_workers_share_one_journal_study(tmp_path):
    storage = str(tmp_path / "study.log")
    workers = [
        _search(tmp_path, storage, "shared", "--n-trials", "4", "--max-total-trials", "4", wait=False) for _ in range(2)
    ]
    for w in workers:
        _, err = w.communicate(timeout=900)
        assert w.returncode == 0, err[-3000:]
    backend = optuna.storages.journal.JournalFileBackend(storage)
    study = optuna.load_study(study_name="shared", storage=optuna.storages.JournalStorage(backend))
    _check_shared_study(study, 4)
    assert os.path.isfile(tmp_path / "logs" / "mappo" / "report_shared.csv")
    assert glob.glob(str(tmp_path / "logs" / "mappo" / "report_shared_history.png"))
    # --trial-id retrains a chosen trial with its hyperparameters
    best = study.best_trial
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "sb3_mets.train",
            "--algo",
            "mappo",
            "--storage",
            storage,
            "--study-name",
            "shared",
            "--trial-id",
            str(best.number),
            "-n",
            "300",
            "-params",
            "n_envs:2",
            "-f",
            "again",
        ],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    config = (tmp_path / "again" / "mappo" / "METS-v1_1" / "METS-v1" / "config.yml").read_text()
    assert f"- {best.params['n_epochs']}\n" in config.split("n_epochs")[1][:40]


@pytest.mark.slow
def test_a_resumed_search_draws_new_trials(tmp_path):
    """Run again on its study, the search does not draw its first trials again (its sampler is seeded --seed plus
    the trials the study has)."""
    storage = str(tmp_path / "study.log")
    for _ in range(2):
        _search(tmp_path, storage, "resumed", "--n-trials", "1", "--sampler", "random", "--seed", "3")
    backend = optuna.storages.journal.JournalFileBackend(storage)
    first, second = optuna.load_study(study_name="resumed", storage=optuna.storages.JournalStorage(backend)).trials
    assert second.params != first.params


def _postgres_binaries():
    for folder in [os.path.dirname(shutil.which("initdb") or ""), *sorted(glob.glob("/usr/lib/postgresql/*/bin"))]:
        if folder and os.path.isfile(os.path.join(folder, "initdb")) and os.path.isfile(os.path.join(folder, "pg_ctl")):
            return folder
    return None


@pytest.fixture
def postgres(tmp_path):
    """A throwaway PostgreSQL server on loopback (skipped, saying why, where none can be started)."""
    pytest.importorskip("psycopg2", reason="psycopg2 is not installed (the tests extra installs psycopg2-binary)")
    bin_dir = _postgres_binaries()
    if bin_dir is None:
        pytest.skip("no PostgreSQL server binaries (initdb, pg_ctl) on PATH or in /usr/lib/postgresql/*/bin")
    import tempfile

    base = tempfile.mkdtemp(prefix="sb3_mets_pg_")  # outside pytest's private tmp tree: the server's user reads it
    os.chmod(base, 0o755)
    data = os.path.join(base, "pgdata")
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    user = []
    if hasattr(os, "geteuid") and os.geteuid() == 0:  # PostgreSQL refuses to run as root
        if shutil.which("runuser") is None:
            pytest.skip("running as root without runuser: cannot start PostgreSQL as another user")
        subprocess.run(["useradd", "-M", "pgtest"], capture_output=True)
        os.chown(base, *_ids("pgtest"))
        user = ["runuser", "-u", "pgtest", "--"]
    init = subprocess.run(
        [*user, f"{bin_dir}/initdb", "-D", str(data), "-U", "optuna", "--auth=trust"], capture_output=True, text=True
    )
    if init.returncode != 0:
        pytest.skip(f"initdb failed: {init.stderr[-300:]}")
    opts = f"-p {port} -k {base} -c listen_addresses=127.0.0.1"
    start = subprocess.run(
        [*user, f"{bin_dir}/pg_ctl", "-D", data, "-o", opts, "-w", "-l", os.path.join(base, "pg.log"), "start"],
        capture_output=True,
        text=True,
    )
    if start.returncode != 0:
        pytest.skip(f"pg_ctl start failed: {start.stderr[-300:]}")
    try:
        yield f"postgresql+psycopg2://optuna@127.0.0.1:{port}/postgres"  # SQLAlchemy 2.1 defaults to psycopg 3
    finally:
        subprocess.run([*user, f"{bin_dir}/pg_ctl", "-D", data, "-m", "fast", "stop"], capture_output=True)
        shutil.rmtree(base, ignore_errors=True)


def _ids(name):
    import pwd

    entry = pwd.getpwnam(name)
    return entry.pw_uid, entry.pw_gid


@pytest.mark.slow
def test_two_workers_share_one_postgresql_study(postgres, tmp_path):
    workers = [_search(tmp_path, postgres, "pg", "--n-trials", "3", "--max-total-trials", "3", wait=False) for _ in range(2)]
    for w in workers:
        _, err = w.communicate(timeout=900)
        assert w.returncode == 0, err[-3000:]
    _check_shared_study(optuna.load_study(study_name="pg", storage=postgres), 3)


def test_bad_optimize_metric(run_cli):
    code, _, err = run_cli("sb3_mets.train", "--algo", "mappo", "-optimize", "--optimize-metric", "speed")
    assert code == 2 and "--optimize-metric 'speed' is invalid" in err
