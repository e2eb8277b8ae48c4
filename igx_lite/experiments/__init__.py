"""The experiments and their analysis (notebooks 04-07).

- ``paper``: experiments 1-3 as the paper sets them (groups, regimes, the live preset, the random baseline)
- ``sweeps``: ``python -m igx_lite reproduce``: run an experiment's sweep, then its tables, figures, recordings
- ``tables``: the paper's table beside ours, and the exploration diagnostics
- ``statistics``: intervals, tests and power, from scipy
- ``verdicts``, ``report``: what the notebooks print about experiments 1-3
- ``figures``: their figures (matplotlib)
- ``pilot``: the pilot that chose the live curiosity scale
- ``exp4``, ``exp4_report``: experiment 4 (the frozen prey, five arms, pre-registered) and its report

May import: the method, ``igx_lite.lab``, ``igx_lite.viz`` and itself.
"""
