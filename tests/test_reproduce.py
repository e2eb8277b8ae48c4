"""The experiment runner: a smoke sweep end to end, resumable, and committed results that match the code."""

import json
from pathlib import Path

import pytest

from igx_lite.experiments.paper import EXPERIMENTS, group_config, groups_of
from igx_lite.experiments.sweeps import reproduce, specs_for
from igx_lite.lab.run_folder import RunFolderError
from igx_lite.lab.sweep import RunSpec
from igx_lite.train_config import TrainConfig

DATA = Path(__file__).resolve().parent.parent / "data"


def test_a_smoke_sweep_writes_every_run_table_figure_and_recording_and_skips_finished_runs(tmp_path, capsys):
    result = reproduce(("exp2",), seeds=2, out=tmp_path, smoke=True, workers=2, progress=False)
    folder = tmp_path / "default"
    for group in groups_of(["exp2"]):
        for seed in range(2):
            assert (folder / group / f"seed_{seed}" / "summary.json").exists()
        assert (folder / "recordings" / f"{group}.rrd").stat().st_size > 0
    assert {"exp2_returns.png", "exp2_intrinsic.png"} <= {p.name for p in (folder / "figures").iterdir()}
    assert json.loads((folder / "results.json").read_text())["groups"].keys() == result["groups"].keys()
    assert "ICM (short)" in (folder / "results.md").read_text() and "-15.66" in capsys.readouterr().out
    # Started again: nothing is trained twice, and no file is written again (tables, figures, recordings).
    stamp = {p: (p.stat().st_mtime_ns, p.read_bytes()) for p in tmp_path.rglob("*") if p.is_file() and p.name != ".lock"}
    reproduce(("exp2",), seeds=2, out=tmp_path, smoke=True, workers=1, progress=False)
    again = {p: (p.stat().st_mtime_ns, p.read_bytes()) for p in tmp_path.rglob("*") if p.is_file() and p.name != ".lock"}
    assert again == stamp, [str(p.relative_to(tmp_path)) for p in again if again[p] != stamp.get(p)]
    # A recording drawn from another model than the run's now (sources.json says which): it, and only it, is
    # drawn again.
    recording, sources = folder / "recordings" / "short_icm.rrd", folder / "recordings" / "sources.json"
    drawn = json.loads(sources.read_text())
    assert drawn.keys() == {p.name for p in (folder / "recordings").glob("*.rrd")}
    sources.write_text(json.dumps({**drawn, recording.name: "0" * 64}))
    reproduce(("exp2",), seeds=2, out=tmp_path, smoke=True, workers=1, progress=False)
    assert recording.stat().st_mtime_ns != stamp[recording][0]
    assert (folder / "recordings" / "long_icm.rrd").stat().st_mtime_ns == stamp[folder / "recordings" / "long_icm.rrd"][0]
    # Another experiment later: its tables join the first one's instead of replacing them.
    reproduce(("exp3",), seeds=2, out=tmp_path, smoke=True, workers=1, progress=False, record=False)
    stored = json.loads((folder / "results.json").read_text())
    assert stored["experiments"] == ["exp2", "exp3"] and "short_icm" in stored["groups"] and "long_igx10" in stored["groups"]
    assert "exp2:" in (folder / "results.md").read_text() and "exp3:" in (folder / "results.md").read_text()


def test_smoke_runs_still_take_gradient_steps_at_either_cadence(tmp_path):
    from igx_lite.experiments.sweeps import smoke_config

    for preset in ("default", "per-step"):
        config = smoke_config(group_config("long_icm", 0, preset))
        assert config.episodes * config.game.max_steps > config.maddpg.warmup + config.maddpg.update_every


def test_a_folder_holding_a_run_of_another_configuration_is_not_taken_for_finished(tmp_path):
    spec = specs_for(("exp1",), 1, "default", tmp_path, smoke=True)[0]
    spec.out.mkdir(parents=True)
    other = spec.config.with_(seed=9)
    (spec.out / "summary.json").write_text(json.dumps({"config": other.to_dict()}))
    with pytest.raises(RunFolderError, match="another configuration"):
        RunSpec(spec.config, spec.out).finished


def test_experiments_share_the_runs_the_paper_reuses():
    assert EXPERIMENTS["exp3"].columns["ICM"] == EXPERIMENTS["exp1"].columns["ICM"]
    assert group_config("short_igx10", 0).game.max_steps == 20 and group_config("short_igx10", 0).goexplore.explore_steps == 10
    assert group_config("long_igx50", 3).goexplore.explore_steps == 50 and group_config("long_maddpg", 0).method == "maddpg"


def committed_summaries():
    """The committed results of reproduce: data/<preset>/<group>/seed_<k>/summary.json."""
    return sorted(p for p in DATA.glob("*/*/seed_*/summary.json") if p.parts[-3] in groups_of(EXPERIMENTS))


@pytest.mark.skipif(not committed_summaries(), reason="no committed results in data/ yet")
def test_every_committed_result_matches_the_experiment_definitions_in_the_code():
    checked = 0
    for path in committed_summaries():
        preset, group, seed = path.parts[-4], path.parts[-3], int(path.parts[-2].split("_")[1])
        stored = json.loads(path.read_text())
        assert TrainConfig.normalised(stored["config"]) == group_config(group, seed, preset).to_dict(), \
            f"{path} is stale: re-run reproduce"
        assert TrainConfig.from_dict(stored["config"]).seed == seed
        assert {"command", "commit", "machine", "date"} <= set(stored["provenance"])
        checked += 1
    assert checked > 0


def test_the_reproduce_command_defaults_to_all_and_names_what_is_allowed(capsys):
    from igx_lite.lab.cli import build_parser

    parser = build_parser()
    assert parser.parse_args(["reproduce"]).what == [] and parser.parse_args(["reproduce", "exp1", "exp3"]).what == ["exp1", "exp3"]
    with pytest.raises(SystemExit) as exit_:
        parser.parse_args(["reproduce", "exp7"])
    assert exit_.value.code == 2 and "expected one of all, baseline, pilot, recording, exp1" in capsys.readouterr().err


def test_reproducing_with_other_seeds_into_a_results_folder_is_refused(tmp_path):
    reproduce(("exp2",), seeds=2, out=tmp_path, smoke=True, workers=1, progress=False, record=False)
    with pytest.raises(RunFolderError, match="use the same --seeds"):
        reproduce(("exp2",), seeds=1, out=tmp_path, smoke=True, workers=1, progress=False, record=False)


def test_a_live_smoke_sweep_shares_the_maddpg_runs_and_tables_full_observability_and_diagnostics(tmp_path):
    result = reproduce(("exp1",), seeds=2, preset="live", out=tmp_path, smoke=True, workers=1, progress=False)
    assert (tmp_path / "default" / "long_maddpg" / "seed_1" / "tests.json").exists()  # trained once, where it lives
    assert not (tmp_path / "live" / "long_maddpg").exists()
    assert {"long_icm", "long_igx50", "long_maddpg"} == set(result["groups"])
    igx = result["groups"]["long_igx50"]
    assert len(igx["test_full_prey"]) == 2 and len(igx["exploration_inside_explore_prey"]) == 2
    text = (tmp_path / "live" / "results.md").read_text()
    assert "full observability (sampled actions)" in text and "exploration diagnostics" in text
    assert (tmp_path / "live" / "recordings" / "long_igx50_full_view.rrd").stat().st_size > 0
    assert not (tmp_path / "live" / "recordings" / "long_maddpg.rrd").exists()  # recorded in default/


def test_the_training_recording_is_written_once_and_checked_against_the_committed_run(tmp_path):
    from igx_lite.experiments.sweeps import write_training_recording

    path = write_training_recording(out=tmp_path, progress=False, smoke=True)
    assert path.name == "training_long_igx50.rrd" and path.stat().st_size > 0
    stamp = path.stat().st_mtime_ns
    assert write_training_recording(out=tmp_path, progress=False, smoke=True) == path and path.stat().st_mtime_ns == stamp
    assert json.loads(path.with_suffix(".json").read_text())["run"] == "no committed run to compare with"
    # A committed run trained on this CPU whose metrics differ from what the recorder's run gives is refused ...
    from igx_lite.lab.provenance import cpu_model

    path.unlink()
    committed = tmp_path / "default" / "long_igx50" / "seed_0"
    committed.mkdir(parents=True)
    (committed / "metrics.csv").write_text("episode,eval_contacts\n2,99.0\n")
    summary = {"provenance": {"machine": {"cpu": cpu_model()}}}
    (committed / "summary.json").write_text(json.dumps(summary))
    with pytest.raises(RunFolderError, match="differs .* this same CPU"):
        write_training_recording(out=tmp_path, progress=False, smoke=True)
    # ... and one trained on another CPU is recorded again, with provenance that says so.
    summary["provenance"]["machine"]["cpu"] = "another CPU"
    (committed / "summary.json").write_text(json.dumps(summary))
    write_training_recording(out=tmp_path, progress=False, smoke=True)
    record = json.loads(path.with_suffix(".json").read_text())
    assert record["same_as_committed"] is False and "retrained on" in record["run"] and "another CPU" in record["run"]


def test_redraw_recordings_draws_every_groups_two_recordings_again_from_its_model(tmp_path):
    """After a change to how recordings are drawn (no model changed): both recordings of every group with a model,
    each of the same RECORDED_EPISODES test episodes, entered in sources.json as drawn from that model."""
    import shutil

    from rerun.chunk import RrdReader

    from igx_lite.experiments.sweeps import RECORDED_EPISODES, redraw_recordings
    from igx_lite.lab.files import drawn_from, repository_root

    run = tmp_path / "default" / "short_icm" / "seed_0"
    shutil.copytree(repository_root() / "data" / "default" / "short_icm" / "seed_0", run)
    written = redraw_recordings(tmp_path, regimes=("default",))
    assert [p.name for p in written] == ["short_icm.rrd", "short_icm_full_view.rrd"]
    for path in written:
        assert drawn_from(path, [run / "model.pt"])
        episodes = {e for chunk in RrdReader(path).stream() if chunk.entity_path == "/about"
                    for e in chunk.to_record_batch().column("episode").to_pylist()}
        assert episodes == set(range(RECORDED_EPISODES))
