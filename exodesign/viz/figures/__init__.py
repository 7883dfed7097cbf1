"""matplotlib figures (Agg, no display): the method's paper figures and a population study's."""
