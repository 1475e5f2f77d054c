"""evolution: descriptor-encoded networks and the paper's genetic algorithm."""
