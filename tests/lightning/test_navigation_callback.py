"""`NavigationEvalCallback` inside `Trainer.fit`: the nav/ metrics are logged, the sanity check is skipped."""

from __future__ import annotations

import numpy as np

from tests.helpers import tiny_unet


def test_callback_inside_fit(navigation_dataset, tmp_path):
    from lightning.pytorch import Trainer

    from datamodules import ExplorationDataModule
    from semsight_bench.lightning.navigation_callback import NavigationEvalCallback

    dm = ExplorationDataModule(data_dir=str(navigation_dataset), batch_size=2, num_workers=0,
                               persistent_workers=False, crop_size=192, augment=False)
    model = tiny_unet(max_steps=2)
    cb = NavigationEvalCallback(every_n=1, episodes=2, layouts=2, max_steps=40, batch_size=2)
    trainer = Trainer(max_steps=2, limit_train_batches=2, limit_val_batches=1, num_sanity_val_steps=1,
                      accelerator="cpu", devices=1, logger=False, enable_checkpointing=False,
                      enable_progress_bar=False, enable_model_summary=False, callbacks=[cb])
    trainer.fit(model, datamodule=dm)
    for key in ("nav/steps", "nav/spl", "nav/success", "nav/exploration_ratio", "nav/frontier_steps",
                "nav/frontier_spl", "nav/steps_vs_frontier"):
        assert key in trainer.callback_metrics, key
        assert np.isfinite(float(trainer.callback_metrics[key]))
    assert cb._runs == 1  # the sanity check was skipped
    assert 0.0 <= float(trainer.callback_metrics["nav/success"]) <= 1.0
