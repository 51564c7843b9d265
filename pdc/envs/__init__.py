"""Tasks: the imitation, tabletop and kitchen envs, their observations, rewards and
terminations as named terms."""
