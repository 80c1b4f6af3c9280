"""Run folders and files: a run's model in the Zoo's layout (:mod:`~sb3_mets.runs.folders.layout`), its run
files and Zoo configs (:mod:`~sb3_mets.runs.folders.files`), values given as text, read without ``eval``
(:mod:`~sb3_mets.runs.folders.values`), and the command line that continues an interrupted run
(:mod:`~sb3_mets.runs.folders.resume`)."""
