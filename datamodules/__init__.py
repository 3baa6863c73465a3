"""LightningDataModules of semsight-bench; select one by class name (``--data ExplorationDataModule``)."""

from datamodules.exploration import ExplorationDataModule, class_weights_from_frequencies

__all__ = ["ExplorationDataModule", "class_weights_from_frequencies"]
