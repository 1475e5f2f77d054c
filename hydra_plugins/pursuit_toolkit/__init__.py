"""Hydra's plugins of the pursuit toolkit (found by hydra in the ``hydra_plugins`` namespace)."""
