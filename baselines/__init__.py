"""baselines: scripted predator teams and Stable-Baselines3 agents on the same game."""
