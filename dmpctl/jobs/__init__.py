"""The jobs of the command line as library functions: one pipeline per job, for every kind.

:mod:`.rollout` (one rollout, its summary, limits), :mod:`.generalize` (many
rollouts, serial or on Dask, the same code), :mod:`.summary` (the one
summarizer), :mod:`.avoid` (obstacle avoidance as coupling terms). Each talks
to a primitive only through :class:`dmpctl.core.primitive.Primitive`.
"""
