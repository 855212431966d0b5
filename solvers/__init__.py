"""NLP backends: each solves an :class:`ocp.nlp.NLP` and returns an :class:`ocp.nlp.NLPResult`."""
