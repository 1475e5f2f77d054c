"""BenchMARL's hydra runner reaches the pursuit task: ``task=pursuit/pursuit``.

Hydra imports every plugin of the ``hydra_plugins`` namespace at start-up; this one adds
the toolkit's configs (``pkg://baselines.conf``: ``task/pursuit/pursuit.yaml``) to the
search path of every hydra app. Under BenchMARL (already imported by its runner) it also
registers the task and its typed config (:func:`baselines.marl_task.register_hydra`);
any other hydra app imports neither torch nor BenchMARL through it.
"""

from __future__ import annotations

import sys

from hydra.core.config_search_path import ConfigSearchPath
from hydra.plugins.search_path_plugin import SearchPathPlugin


class PursuitSearchPath(SearchPathPlugin):
    """Appends ``pkg://baselines.conf`` to hydra's config search path."""

    def manipulate_search_path(self, search_path: ConfigSearchPath) -> None:
        """Add the toolkit's configs; under BenchMARL, register the pursuit task."""
        search_path.append(provider="pursuit-toolkit", path="pkg://baselines.conf")
        if "benchmarl" in sys.modules:
            from baselines.marl_task import register_hydra

            register_hydra()
