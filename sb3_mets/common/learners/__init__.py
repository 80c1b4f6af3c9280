"""The learner bases: what every sb3_mets learner is on a METS VecEnv
(:class:`~sb3_mets.common.learners.mets_model.METSModelMixin`), the joint off-policy learners' base, the actor
mixin of the policies, and the registry's entry for a learner (:class:`~sb3_mets.common.learners.spec.LearnerSpec`).
"""
