"""Choosing the live preset's curiosity scale on pilot seeds (notebook 04, section 7).

``python -m igx_lite reproduce pilot`` trains live I-Go-Explore (experiment 1's 100-step episodes,
50 exploration steps) once per candidate eta and pilot seed, then picks the eta whose predators'
intrinsic / extrinsic ratio over a run (the mean over pilot seeds) lies nearest the middle of
``LIVE_RATIO_BAND`` on a log scale. Only training-time ratios are read: the pilot never looks at a
test return, and its seeds are none of the experiments' (0..4) nor test seeds. The record,
``data/live_pilot/pilot.json``, names the chosen eta; ``experiments.LIVE_ETA`` must equal it
(``tests/test_live.py`` checks the committed record).
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np

from igx_lite.experiments.paper import LIVE_ETA, LIVE_RATIO_BAND, group_config
from igx_lite.lab.files import atomic_write_json
from igx_lite.lab.provenance import provenance
from igx_lite.lab.sweep import RunSpec, run_all

PILOT_ETAS = (0.01, 0.03, 0.1, 0.3)
"""Candidate curiosity scales, a factor of about 3 apart."""
PILOT_SEEDS = (900, 901)
"""Run seeds of the pilot: not the experiments' seeds, and its tests are never read."""


def pilot_specs(out: Path, smoke: bool = False) -> list[RunSpec]:
    from igx_lite.experiments.sweeps import smoke_config

    specs = []
    for eta in PILOT_ETAS:
        for seed in PILOT_SEEDS:
            config = group_config("long_igx50", seed, "live")
            config = dataclasses.replace(config, icm=dataclasses.replace(config.icm, eta=eta))
            config = smoke_config(config) if smoke else config
            specs.append(RunSpec(config, out / f"eta{eta}_seed{seed}", "python -m igx_lite reproduce pilot"))
    return specs


def predator_ratio(summary: dict) -> float | None:
    """The mean over predators of a run's intrinsic / extrinsic ratio (None where it has none)."""
    ratio = summary["exploration"]["intrinsic_ratio"]
    values = [v for k, v in ratio.items() if k.startswith("adversary") and v is not None]
    return float(np.mean(values)) if values else None


def choose_eta(ratios: dict[float, list[float]], band=LIVE_RATIO_BAND) -> float | None:
    """The eta whose mean ratio is nearest the band's middle on a log scale (its geometric mean);
    None when no eta has a ratio on every seed (runs too short to meet any extrinsic reward)."""
    middle = math.log(math.sqrt(band[0] * band[1]))
    usable = {eta: float(np.mean(r)) for eta, r in ratios.items() if r and all(v is not None and v > 0 for v in r)}
    if not usable:
        return None
    return min(usable, key=lambda eta: abs(math.log(usable[eta]) - middle))


def reproduce_pilot(out: str | Path = "data", workers: int = 2, smoke: bool = False, progress: bool = True,
                    executor=None, batch_seeds: int | None = 1) -> dict:
    """Train the pilot runs (finished ones are skipped), choose eta, write ``out/live_pilot/pilot.json``."""
    folder = Path(out) / "live_pilot"
    specs = pilot_specs(folder, smoke)
    summaries = run_all(specs, workers=workers, executor=executor, progress=progress, batch_seeds=batch_seeds)
    ratios: dict[float, list] = {}
    for spec, s in zip(specs, summaries):
        ratios.setdefault(spec.config.icm.eta, []).append(predator_ratio(s))
    chosen = choose_eta(ratios)
    record = {
        "what": "live I-Go-Explore (experiment 1) per candidate eta and pilot seed: the predators' mean "
                "intrinsic / extrinsic reward ratio over the run; chosen: nearest the band's geometric middle",
        "band": list(LIVE_RATIO_BAND),
        "seeds": list(PILOT_SEEDS),
        "ratios": {str(eta): r for eta, r in ratios.items()},
        "prey_ratios": {str(spec.config.icm.eta) + f"_seed{spec.config.seed}":
                        s["exploration"]["intrinsic_ratio"]["agent_0"] for spec, s in zip(specs, summaries)},
        "chosen_eta": chosen,
        "smoke": smoke,
        "provenance": provenance("python -m igx_lite reproduce pilot" + (" --smoke" if smoke else "")),
    }
    path = atomic_write_json(folder / "pilot.json", record)
    for eta, r in ratios.items():
        mean = np.mean([v for v in r if v is not None]) if any(v is not None for v in r) else float("nan")
        print(f"eta {eta:<5g} predators' intrinsic / extrinsic ratio per seed "
              f"{', '.join('-' if v is None else f'{v:.3f}' for v in r)} (mean {mean:.3f})")
    print(f"chosen: eta = {chosen} (band {LIVE_RATIO_BAND}); the live preset uses LIVE_ETA = {LIVE_ETA}"
          + (" (no eta has a ratio on every pilot seed: nothing to choose from)" if chosen is None else ""))
    if not smoke and chosen != LIVE_ETA:
        print(f"warning: the pilot chose {chosen}, not LIVE_ETA = {LIVE_ETA}: update igx_lite.experiments.paper.LIVE_ETA")
    print(f"wrote {path}")
    return record
