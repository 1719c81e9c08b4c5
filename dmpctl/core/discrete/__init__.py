"""Discrete DMPs (Ijspeert/Schaal 2006 and Pastor 2009 forms): model, fit, exact rollout."""
