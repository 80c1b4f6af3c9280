"""The buffers: MAPPO's chunked rollout buffer (:mod:`~sb3_mets.common.buffers.rollout`) and the joint
off-policy learners' replay buffer (:mod:`~sb3_mets.common.buffers.joint`)."""
