"""The VecEnv an algorithm needs, built for it: ``make_vec_env(algo=...)``, an env id given to a learner, and the env
an exported actor reads (``OnnxActor.make_env``)."""

from __future__ import annotations

import numpy as np
import pytest

from sb3_mets import ETSMAPPO, IQL, QMIX, make_vec_env
from sb3_mets.algos import ALGO_ENV_KWARGS, ALGOS
from sb3_mets.envs import EnvVersionError


@pytest.mark.parametrize("algo", sorted(ALGO_ENV_KWARGS))
def test_make_vec_env_sets_what_the_algorithm_needs(algo):
    venv = make_vec_env(2, seed=0, algo=algo, max_steps=12)
    needs = {k: v for k, v in ALGO_ENV_KWARGS[algo].items() if v is not None}
    config = venv.mets_config.to_dict()
    assert {k: config[k] for k in needs} == needs and config["max_steps"] == 12
    obs = venv.reset()
    assert isinstance(obs, dict) == (config["obs_type"] in ("dict", "ego_dict")) and venv.num_envs == 6


def test_make_vec_env_refuses_a_contradiction_and_an_unknown_name():
    with pytest.raises(ValueError, match=r"algo='ets_mappo' runs with obs_type='dict', but obs_type='flat' was given"):
        make_vec_env(1, algo="ets_mappo", obs_type="flat")
    with pytest.raises(ValueError, match=r"gcla=True, but gcla=False"):
        make_vec_env(1, algo="gcla_mappo", gcla=False)
    with pytest.raises(ValueError, match=r"algo='ppo' is unknown; allowed: .*ets_mappo"):
        make_vec_env(1, algo="ppo")


@pytest.mark.parametrize("cls, args", [(ETSMAPPO, ("MAPPOPolicy",)), (QMIX, ()), (IQL, ())])
def test_a_learner_takes_an_env_id(cls, args):
    model = cls(*args, env="METS-v1", seed=0)
    name = next(n for n, c in ALGOS.items() if c is cls)
    needs = {k: v for k, v in ALGO_ENV_KWARGS[name].items() if v is not None}
    assert model.env.num_envs == 3 and model.n_agents == 3  # one env copy of the default scenario
    assert {k: model.env_config[k] for k in needs} == needs and model.env_id == "METS-v1"
    actions, _ = model.predict(model.env.reset(), deterministic=True)
    assert actions.shape == (3,)


def test_a_retired_or_unknown_env_id_is_refused():
    with pytest.raises(EnvVersionError, match="'METS-v0' is retired.*'METS-v1'"):
        ETSMAPPO("MAPPOPolicy", "METS-v0")
    with pytest.raises(ValueError, match="'CartPole-v1' is unknown; allowed: METS-v1"):
        QMIX(env="CartPole-v1")


def test_each_learner_declares_its_name_and_what_it_reads():
    for name, cls in ALGOS.items():
        if hasattr(cls, "algo_name"):  # ours; the independent PPOs are SB3's own classes
            assert cls.algo_name == name and cls.env_reads == ALGO_ENV_KWARGS[name]
    assert ALGO_ENV_KWARGS["ets_mappo"] == {"obs_type": "dict", "gcla": True}
    assert ALGO_ENV_KWARGS["ippo"] == {"obs_type": "flat", "gcla": False}
    # the joint learners' buffers keep one reward per team step: the team's
    assert ALGO_ENV_KWARGS["iql"] == {**ALGO_ENV_KWARGS["ippo"], "reward_split": "shared"}
    assert ALGO_ENV_KWARGS["qmix"]["reward_split"] == "shared"


def test_every_reader_takes_a_learners_needs_from_its_one_declaration():
    """The CLIs' names, the env values, the tables' labels and the search spaces all come from the registry's
    LEARNERS: a learner declared there is known everywhere."""
    from sb3_mets.algos import LABELS, LEARNERS, PLANNERS
    from sb3_mets.hpo import CONVERTERS, SAMPLERS, SPACES

    assert set(ALGOS) == set(LEARNERS) == set(SAMPLERS) == set(CONVERTERS)
    assert set(LABELS) == set(LEARNERS) | set(PLANNERS) and len(set(LABELS.values())) == len(LABELS)
    for name, spec in LEARNERS.items():
        assert spec.name == name and spec.search_space in SPACES and LABELS[name] == spec.label
        assert ALGOS[name] is spec.cls and ALGO_ENV_KWARGS[name] == dict(spec.env_reads)


def test_a_gcla_mismatch_names_the_variant_for_that_env():
    from sb3_mets.mappo import EgoMAPPO, ETSMAPPOConv, STEEMAPPOMasked

    with pytest.raises(ValueError, match=r"make the env with gcla=False, or use ets_mappo_masked for this env"):
        STEEMAPPOMasked("MAPPOPolicy", make_vec_env(1, obs_type="dict", gcla=True))
    with pytest.raises(ValueError, match=r"make the env with gcla=True, or use stee_mappo for this env"):
        ETSMAPPO("MAPPOPolicy", make_vec_env(1, obs_type="dict", gcla=False))
    assert ETSMAPPOConv.variant_with(gcla=False) is None and EgoMAPPO.variant_with(gcla=True) is None


def test_the_env_layer_builds_what_a_learner_requires():
    from sb3_mets.envs import build_vec_env

    venv = build_vec_env(1, required={"obs_type": "dict"}, required_by="MyLearner", max_steps=12)
    assert venv.mets_config.obs_type == "dict" and venv.mets_config.max_steps == 12
    with pytest.raises(ValueError, match=r"MyLearner runs with obs_type='dict', but obs_type='flat' was given"):
        build_vec_env(1, required={"obs_type": "dict"}, required_by="MyLearner", obs_type="flat")


def test_a_subclass_finds_its_registered_name():
    class MyETS(ETSMAPPO):
        pass

    assert MyETS.algo_name == "ets_mappo" and MyETS.make_env(1).mets_config.gcla
    with pytest.raises(ValueError, match=r"MyETS runs with gcla=True, but gcla=False was given"):
        MyETS.make_env(1, gcla=False)


def test_the_exported_actor_builds_the_env_it_reads(tmp_path):
    pytest.importorskip("onnxruntime")
    from sb3_mets.deploy import OnnxActor
    from sb3_mets.runs.onnx_export import export_actor

    venv = make_vec_env(2, seed=5, algo="ets_mappo", agent_id=True, max_steps=12)
    model = ETSMAPPO("MAPPOPolicy", venv, seed=0)
    onnx_path, _ = export_actor(model, str(tmp_path / "actor.onnx"), "ets_mappo", model.env_config)
    actor = OnnxActor(onnx_path)
    assert actor.layout["env_id"] == "METS-v1" and actor.layout["env_config"]["obs_type"] == "flat"
    env = actor.make_env(2, seed=5)
    assert env.config.to_dict() == {**model.env_config, "obs_type": "flat"}
    venv.seed(5)  # the model seeded its env with its own seed
    obs, dict_obs = env.reset(), venv.reset()
    assert np.array_equal(obs, dict_obs["obs"])  # the model's own observations, flat
    assert np.array_equal(actor.predict(obs)[0], model.predict(dict_obs, deterministic=True)[0])
    assert actor.make_env(max_steps=20).config.max_steps == 20
    with pytest.raises(ValueError, match=r"grid_size 20×20 in the actor vs 30×30 asked"):
        actor.make_env(grid_size=(30, 30))
