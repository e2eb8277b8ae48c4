"""Recording a training run: episodes, exploration segments, archive, frontier and the policy's cells."""

from rerun.chunk import RrdReader

from igx_lite.env import GameConfig
from igx_lite.goexplore import GoExploreConfig
from igx_lite.maddpg import MADDPGConfig
from igx_lite.train import TrainConfig, Trainer
from igx_lite.training_recording import TrainingRecorder

TINY = TrainConfig(method="igx", episodes=6, seed=0, game=GameConfig(max_steps=12), eval_every=2, eval_episodes=1,
                   test_episodes=1, checkpoint_every=2, goexplore=GoExploreConfig(explore_steps=7),
                   maddpg=MADDPGConfig(hidden=8, batch_size=16, warmup=16, update_every=4))


def rows_by_entity(path):
    rows = {}
    for chunk in RrdReader(path).stream():
        rows[chunk.entity_path] = rows.get(chunk.entity_path, 0) + chunk.num_rows
    return rows


def test_an_igx_training_recording_shows_episodes_exploration_archive_frontier_and_policy_cells(tmp_path):
    trainer, recorder = Trainer(TINY), TrainingRecorder(every=2)
    trainer.train(progress=False, on_episode=recorder)
    assert recorder.episodes == [0, 2, 4]
    assert recorder.starts == [0, 2 * (12 + 7), 4 * (12 + 7)], "episodes sit at their global step, exploration included"
    rows = rows_by_entity(recorder.write(tmp_path / "train.rrd", trainer))
    for name in trainer.game.agent_names:
        assert rows[f"/world/agents/{name}"] >= 3 * 13
        assert rows[f"/world/exploration/{name}"] == 3
        assert rows[f"/world/archive/{name}"] == 3 and rows[f"/world/policy_cells/{name}"] >= 1
        assert rows.get(f"/world/frontier/{name}", 0) >= 1


def test_an_icm_training_recording_has_no_archive_but_the_policy_cells(tmp_path):
    trainer, recorder = Trainer(TINY.with_(method="icm")), TrainingRecorder(every=3)
    trainer.train(progress=False, on_episode=recorder)
    rows = rows_by_entity(recorder.write(tmp_path / "icm.rrd", trainer))
    assert not any("archive" in e or "exploration" in e for e in rows)
    assert rows["/world/policy_cells/agent_0"] >= 1
