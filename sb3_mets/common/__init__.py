"""Parts several tools and algorithms share, by subject: torch modules (:mod:`~sb3_mets.common.nets`), learner
bases (:mod:`~sb3_mets.common.learners`), buffers (:mod:`~sb3_mets.common.buffers`) and records
(:mod:`~sb3_mets.common.records`)."""
