"""The ``pursuit`` command and the team registry, on top of the three packages.

Dependencies go one way: ``pursuit_env`` <- ``evolution`` <- ``baselines`` <-
``pursuit``. This package is the only one that knows every kind of team.
"""
