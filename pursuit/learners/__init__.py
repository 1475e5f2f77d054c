"""The comparison of every learner of the toolkit as one resumable sweep (``pursuit experiment
learners``): each (learner, training seed) is a task on the experiment executors
(``evolution.experiments.executors``: local processes or Ray) that trains one run into its own
folder and scores it on the held-out protocol; then the aggregates over runs with ``rliable``.

- :mod:`.catalog`: the learners, their training commands and budgets.
- :mod:`.tasks`: one task (train, evaluate, count, read the learning curve).
- :mod:`.sweep`: the tasks of a sweep folder, skipped when finished, and the per-run table.
- :mod:`.aggregate`: IQM / mean with stratified-bootstrap CIs, probability of improvement,
  performance profiles and sample-efficiency curves.
- :mod:`.cli`: the command line.
"""
