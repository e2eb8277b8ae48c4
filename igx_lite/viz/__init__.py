"""Recordings for the rerun viewer, and the colours every figure shares.

- ``recording``: episodes as ``.rrd`` files, with their blueprint (``episode_layout``: where the views sit;
  ``recording_layers``: grids, paths and series drawn under the agents; ``recording_checks``: inputs checked
  before a file is touched, the file read back before it takes its name)
- ``comparison``: two arms' episodes side by side in one recording, on the same resets and frames
- ``training_recording``: a whole training run (archives, policy cells, detachment)
- ``curiosity_maps``: where a curiosity module is surprised, as a grid over the arena
- ``viewer``: open a recording in the browser or inline in a notebook
- ``palette``: one colour per role and method

May import: the method, ``igx_lite.lab`` and itself.
"""
