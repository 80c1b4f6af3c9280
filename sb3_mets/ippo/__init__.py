"""Independent PPO baselines: SB3's and sb3-contrib's own algorithms on the parameter-shared METS VecEnv.

Every VecEnv slot is a UAV, so one policy is shared by the UAVs (parameter sharing) and each slot's value is
learned from that UAV's own flat observation (independent learning: no centralized critic, unlike MAPPO).
The configuration (``zoo_configs/ippo*.yml``) and the env make them ours:

- ``ippo``: :class:`stable_baselines3.PPO` with ``"MlpPolicy"``;
- ``ippo_lstm``: :class:`sb3_contrib.RecurrentPPO` with ``"MlpLstmPolicy"`` (an LSTM in actor and critic),
  whose one change is a speed trick: :class:`RecurrentPPO` below names sb3-contrib's ``MlpLstmPolicy`` with
  its training pass over sequences in one LSTM call (:func:`lstm_over_sequences`,
  the same computation; docs/PERFORMANCE.md gives what it saves);
- ``ippo_masked``: :class:`sb3_contrib.MaskablePPO` with ``"MlpPolicy"``, reading the VecEnv's action masks
  (``env_method("action_masks")``: the moves that end within ``d_safe`` of a known obstacle are never taken).

These classes are SB3's, so they declare no ``algo_name`` or ``env_reads`` of their own: :data:`LEARNERS`
says what the registry needs of them (what they read, :data:`ENV_READS`; their labels; their search space),
and what a saved model needs beyond SB3's own data (the algorithm's name, the env id and the scenario) is set
on the model by :func:`sb3_mets.common.records.provenance.record_origin`, which the training CLI calls; SB3's ``save``
writes a model's attributes into its ``.zip``.
"""

from __future__ import annotations

from typing import ClassVar

import sb3_contrib
import torch as th
from sb3_contrib import MaskablePPO
from sb3_contrib.common.recurrent.policies import RecurrentActorCriticPolicy
from sb3_contrib.ppo_recurrent.policies import MlpLstmPolicy as ContribMlpLstmPolicy
from stable_baselines3 import PPO

from sb3_mets.common.learners.spec import LearnerSpec

__all__ = ["ENV_READS", "IPPO_VARIANTS", "LEARNERS", "MlpLstmPolicy", "RecurrentPPO", "lstm_over_sequences"]


def lstm_over_sequences(
    features: th.Tensor, lstm_states: tuple[th.Tensor, th.Tensor], episode_starts: th.Tensor, lstm: th.nn.LSTM
) -> tuple[th.Tensor, tuple[th.Tensor, th.Tensor]]:
    """``RecurrentActorCriticPolicy._process_sequence`` of sb3-contrib (same arguments, same outputs): the LSTM
    over ``n_seq`` padded sequences, its state reset where an episode starts.

    Why: sb3-contrib steps the LSTM one time step per call whenever any sequence of the minibatch starts an
    episode, which with METS's 50-step episodes is every minibatch: 50 calls forward and as many backward
    per LSTM. Its rollout buffer cuts the sequences at episode starts, so an episode can only start at a
    sequence's first step; then resetting the initial state there and one call over the whole sequence is the
    same computation (the outputs equal to the bit, the weights' gradients up to the rounding of their sums
    over steps; ``tests/test_ippo.py`` checks both). Any other layout goes the step-by-step way.
    """
    n_seq = lstm_states[0].shape[1]
    sequences = features.reshape((n_seq, -1, lstm.input_size)).swapaxes(0, 1)
    starts = episode_starts.reshape((n_seq, -1)).swapaxes(0, 1)
    if not th.all(starts[1:] == 0.0):
        return RecurrentActorCriticPolicy._process_sequence(features, lstm_states, episode_starts, lstm)
    keep = (1.0 - starts[0]).view(1, n_seq, 1)
    output, lstm_states = lstm(sequences, (keep * lstm_states[0], keep * lstm_states[1]))
    return th.flatten(output.transpose(0, 1), start_dim=0, end_dim=1), lstm_states


class MlpLstmPolicy(ContribMlpLstmPolicy):
    """sb3-contrib's ``MlpLstmPolicy``, its LSTM run over a minibatch's sequences in one call
    (:func:`lstm_over_sequences`) rather than one call per time step."""

    _process_sequence = staticmethod(lstm_over_sequences)


class RecurrentPPO(sb3_contrib.RecurrentPPO):
    """sb3-contrib's ``RecurrentPPO`` as it is, ``"MlpLstmPolicy"`` naming :class:`MlpLstmPolicy` above."""

    policy_aliases: ClassVar[dict[str, type]] = {**sb3_contrib.RecurrentPPO.policy_aliases, "MlpLstmPolicy": MlpLstmPolicy}


#: the env values every independent learner reads: each UAV's own (flat) observation, GCLA off
ENV_READS = {"obs_type": "flat", "gcla": False}

#: the independent learners by name
IPPO_VARIANTS = {"ippo": PPO, "ippo_lstm": RecurrentPPO, "ippo_masked": MaskablePPO}

#: what the registry needs of them, declared here as our learners declare it on their classes
LEARNERS = (
    LearnerSpec("ippo", PPO, ENV_READS, "IPPO", "ppo"),
    LearnerSpec("ippo_lstm", RecurrentPPO, ENV_READS, "IPPO-LSTM", "ppo"),
    LearnerSpec("ippo_masked", MaskablePPO, ENV_READS, "IPPO (masked)", "ppo"),
)
