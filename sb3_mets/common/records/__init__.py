"""What is written and kept: atomic file writes (:mod:`~sb3_mets.common.records.io`) and a model's provenance, the
record a ``.zip`` carries and the one check that refuses a wrong model (:mod:`~sb3_mets.common.records.provenance`)."""
