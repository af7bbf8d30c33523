"""Controllers written by hand, not learned: the scripted three-phase operator (``scripted``), its
rules for the other crane (``rules``: the residual network's prior and the demonstrator), and the
tracking controller that drives a planned q(t) through the environment (``track``).

They read the environment's state and observations and depend on nothing that learns or plans:
the learner, the planners and the evaluation all use them.
"""
