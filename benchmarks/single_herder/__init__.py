"""The paper's single-herder benchmark (Mao & Ray, Fig. 3-6): CA, AA and AA+DTB on herding_v0.

Run ``python -m benchmarks.single_herder --help``. Modules: :mod:`.methods` (the learners),
:mod:`.settings` (parameters and ``--set`` overrides), :mod:`.cases` (the six cases and the
fixed evaluation starts), :mod:`.job` (one method x seed training job, checkpointed and
resumable), :mod:`.evaluation` (greedy evaluation), :mod:`.figures`, :mod:`.report`.
"""
