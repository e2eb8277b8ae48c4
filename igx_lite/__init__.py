"""igx_lite: MADDPG, a curiosity module per agent, and Go-Explore's exploration phase (I-Go-Explore)
on the partially observable predator-prey game; one module per notebook of the course.

    env, parallel, rollout, recording      notebook 00, the game
    maddpg, replay, train, runs, evaluate  notebook 01, MADDPG and the training loop
    icm, curiosity                         notebook 02, curiosity
    goexplore, detachment                  notebook 03, Go-Explore and detachment
    experiments, reproduce                 notebooks 04-06, the paper's experiments

The command line: ``python -m igx_lite --help``.
"""

__version__ = "0.1.0"
