"""Tasks that ship with the core: joint-space trajectories and their tracking metrics."""
