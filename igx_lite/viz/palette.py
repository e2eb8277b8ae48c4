"""The kit's colours, in one place: every figure and every recording takes them from here.

Two meanings, never mixed:

* **agents** (:data:`PREDATOR_COLORS`, :data:`PREY_COLORS`): the predators in warm reds and
  purples, the prey in green; the same in the matplotlib figures and in the rerun recordings.
* **methods** (:data:`METHOD_COLORS`): one colour per method wherever methods are compared;
  a variant of a method (shorter episodes, a shorter exploration phase, the paper's settings)
  is a lighter or darker shade of its method's colour (:func:`method_color`).

Colours are RGB floats in [0, 1], which matplotlib takes as they are; the recordings turn
them into bytes (:func:`igx_lite.viz.recording_layers.rgb8`).
"""

from __future__ import annotations

import numpy as np

PREDATOR_COLORS = ((0.85, 0.15, 0.15), (0.8, 0.2, 0.7), (0.5, 0.3, 0.9))
"""One colour per predator (repeated beyond three): red, magenta, violet."""
PREDATOR_COLOR_NAMES = ("red", "magenta", "violet")
"""The words for :data:`PREDATOR_COLORS`, in the notes and titles."""
PREY_COLORS = ((0.2, 0.7, 0.25), (0.1, 0.5, 0.5))
"""One colour per prey (repeated beyond two): green, teal."""

METHOD_COLORS = {
    "maddpg": (0.45, 0.45, 0.45),  # grey: the baseline
    "icm": (0.12, 0.47, 0.71),  # blue
    "igx": (1.0, 0.5, 0.05),  # orange
    "ge": (0.5, 0.55, 0.1),  # olive: Go-Explore without curiosity (apart from I-Go-Explore's darker "paper" shade)
}
"""One colour per method (``TrainConfig.method``)."""
METHOD_NAMES = {"maddpg": "MADDPG", "icm": "ICM", "igx": "I-Go-Explore", "ge": "Go-Explore"}
"""How figures and tables name the methods."""
VARIANT_WORDS = ("short", "10 steps", "paper")
"""Words in a label that mark a variant of its method: drawn in a shade of the method's colour."""


def role_names(n_predators: int, n_agents: int) -> list[str]:
    """Each agent's role as figures and recordings label it: ``predator 0``..., then ``prey`` (or ``prey 0``...)."""
    n_prey = n_agents - n_predators
    prey = ["prey"] if n_prey == 1 else [f"prey {k}" for k in range(n_prey)]
    return [f"predator {k}" for k in range(n_predators)] + prey


def agent_colors(n_predators: int, n_agents: int) -> np.ndarray:
    """(n_agents, 3) floats in [0, 1]: one colour per agent, :data:`PREDATOR_COLORS` then :data:`PREY_COLORS`."""
    colors = [PREDATOR_COLORS[k % len(PREDATOR_COLORS)] for k in range(n_predators)]
    colors += [PREY_COLORS[k % len(PREY_COLORS)] for k in range(n_agents - n_predators)]
    return np.array(colors)


def method_of(label: str) -> str:
    """The method a figure label names ("I-Go-Explore (short)" -> "igx", "ICM (live)" -> "icm")."""
    base = label.split(" (")[0].strip()
    for method, name in METHOD_NAMES.items():
        if base == name or base == method:
            return method
    raise ValueError(f"label {label!r} names no method: expected it to start with one of "
                     f"{', '.join(METHOD_NAMES.values())}")


def method_color(label: str) -> tuple[float, float, float]:
    """The colour of a method's label; a variant (see :data:`VARIANT_WORDS`) gets a lighter shade,
    "(paper)" a darker one, so that a method and its variant sit side by side and stay apart."""
    color = np.array(METHOD_COLORS[method_of(label)])
    words = label.lower()
    if "paper" in words:
        color = 0.6 * color  # darker
    elif any(word in words for word in VARIANT_WORDS):
        color = color + 0.5 * (1.0 - color)  # lighter
    return tuple(float(c) for c in color)


FALLBACK_COLORS = ((0.12, 0.47, 0.71), (1.0, 0.5, 0.05), (0.17, 0.63, 0.17), (0.84, 0.15, 0.16), (0.58, 0.4, 0.74),
                   (0.55, 0.34, 0.29))
"""Colours by position (matplotlib's tab10), for labels that name no method of the kit or share a method's colour."""


def label_colors(labels) -> dict[str, tuple[float, float, float]]:
    """One colour per label: its method's (:func:`method_color`) where every label names a method and no two
    share a colour; else :data:`FALLBACK_COLORS`, by position (experiment 5's "Matched continuation" names no
    method, and its two live Go-Explore arms would share one colour)."""
    labels = list(labels)
    try:
        colors = {label: method_color(label) for label in labels}
    except ValueError:  # a label that names no method
        colors = {}
    if len(set(colors.values())) < len(labels):
        colors = {label: FALLBACK_COLORS[k % len(FALLBACK_COLORS)] for k, label in enumerate(labels)}
    return colors
