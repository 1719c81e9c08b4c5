"""The discrete kind's rollout parameters: none besides start, goal, v0 and timing."""

ROLLOUT_OPTIONS: tuple = ()
