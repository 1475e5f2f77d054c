"""pursuit_common: the ground floor under the game and its learners.

Helpers that are not the game: atomic file writes (:mod:`pursuit_common.atomic`),
the command-line pieces every subcommand shares (:mod:`pursuit_common.cli_args`),
small statistics (:mod:`pursuit_common.stats`) and the numba cache's freshness check
(:mod:`pursuit_common.numba_cache`). It imports no other package of the project.
"""
