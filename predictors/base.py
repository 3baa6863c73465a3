"""``ForesightPredictor``: the LightningModule every predictor subclasses.

The contract of a subclass (checked at the first forward pass, with a one-line error):

- call ``super().__init__(**kwargs)`` first, then assign ``self.net``: a plain ``nn.Module`` with
  ``forward(x (B,C_in,H,W) float, query (B,) long) -> (global_logits (B,10,H,W), target_logits (B,1,H,W))``;
  ``self.in_channels`` tells it how many input channels to expect (14 for the standard encoding);
- that is all a learned predictor needs. A rule-based baseline subclasses ``NonLearnedPredictor``
  instead; one that must be estimated from the train split sets ``needs_fitting = True`` and
  implements ``fit_baseline(datamodule)`` and ``fitted``.

This class adds the masked loss (``MaskedLossMixin``), train/val/test/predict steps, logging under
stable names (``train/loss``, ``val/loss``, ``val/<metric>``, ``test/<metric>``), Adam with the
paper's polynomial LR decay stepped per iteration, optional channels_last, the class path in every
checkpoint (so ``--ckpt_path``, ``navigate --ckpt`` and ``figures`` rebuild the right class), and
checks that a checkpoint's / the data's channel count match the model's.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import torch
from lightning.pytorch import LightningModule
from torch import Tensor, nn

from predictors.kernels import LOSS_KERNELS, check_kernel, loss_kernel
from predictors.loss import MaskedLossMixin, Supervision, TargetSupervision
from predictors.tta import dihedral_average
from semsight_bench.encoding import LABEL_MASK
from semsight_bench.errors import UserError
from semsight_bench.lightning.foresight_metrics import ForesightMetrics
from semsight_bench.semantics import NUM_CLASSES, NUM_ROOM_CLASSES, OUTSIDE

#: Lightning's instantiator for hyperparameters that carry ``_class_path`` (what LightningCLI writes).
CLI_INSTANTIATOR = "lightning.pytorch.cli.instantiate_module"


def class_path(cls: type) -> str:
    """The dotted import path of a class, as written into checkpoints (``predictors.pspnet.PSPNet``)."""
    return f"{cls.__module__}.{cls.__qualname__}"


def stamp_class(checkpoint: dict[str, Any], cls: type) -> None:
    """Write the class path into a checkpoint dict the way LightningCLI does, plus ``predictor_class``.

    ``hyper_parameters`` then holds ``_class_path`` and ``_instantiator`` like a checkpoint of a model
    that LightningCLI built, so ``--ckpt_path`` and ``load_from_checkpoint`` treat both alike.
    """
    checkpoint["predictor_class"] = class_path(cls)
    hparams = checkpoint.setdefault("hyper_parameters", {})
    if "_class_path" not in hparams:
        hparams["_class_path"] = class_path(cls)
        hparams["_instantiator"] = CLI_INSTANTIATOR


def poly_lr_factor(step: int, total_steps: int, lr: float, min_lr: float, power: float) -> float:
    """Multiplier of ``lr`` at ``step``: ((1 - t/T)^power * (lr - min_lr) + min_lr) / lr, t clipped to T."""
    t = min(max(step, 0), total_steps)
    return ((1.0 - t / total_steps) ** power * (lr - min_lr) + min_lr) / lr


class MissingNet(nn.Module):
    """Placeholder for ``self.net`` until a subclass assigns its network; calling it explains the contract."""

    def __init__(self, owner: str) -> None:
        super().__init__()
        self.owner = owner

    def forward(self, x: Tensor, query: Tensor) -> tuple[Tensor, Tensor]:
        raise UserError(f"{self.owner}: assign self.net (an nn.Module mapping (x, query) to (global "
                        f"(B,10,H,W), target (B,1,H,W)) logits) in __init__ after super().__init__()")


def check_net_outputs(owner: str, x: Tensor, out: Any, size: tuple[int, int] | None = None) -> None:
    """Refuse a net whose outputs do not follow the predictor contract, naming what is wrong (``size``: the
    logits' expected height and width when not the input's)."""
    if not (isinstance(out, (tuple, list)) and len(out) == 2 and all(isinstance(t, Tensor) for t in out)):
        raise UserError(f"{owner}.net: must return a tuple (global_logits, target_logits), got "
                        f"{type(out).__name__}")
    b = x.shape[0]
    h, w = size if size is not None else x.shape[-2:]
    for label, tensor, channels in (("global_logits", out[0], NUM_CLASSES), ("target_logits", out[1], 1)):
        if tuple(tensor.shape) != (b, channels, h, w):
            raise UserError(f"{owner}.net: {label} has shape {tuple(tensor.shape)}, expected "
                            f"{(b, channels, h, w)}")


class ForesightPredictor(MaskedLossMixin, LightningModule):
    """Base LightningModule of all predictors: loss, steps, metrics, optimiser and schedule."""

    #: False for rule-based baselines: no optimiser, ``fit`` only prepares them (see NonLearnedPredictor).
    learned: bool = True
    #: The network: assigned by each subclass in ``__init__`` (see the module docstring for its signature).
    net: nn.Module

    def __init__(self, in_channels: int = 14, supervision: Supervision = "unexplored",
                 lambda_global: float = 1.0, lambda_area: float = 1.0,
                 class_weights: Sequence[float] | Tensor | None = None, lr: float = 5e-4,
                 min_lr: float = 1e-5, poly_power: float = 0.9, weight_decay: float = 0.0,
                 max_steps: int | None = None, channels_last: bool = False, metric_tolerance: int = 2,
                 target_supervision: TargetSupervision = "unobserved", all_queries: bool = False,
                 lambda_dice: float = 0.0, tta: bool = False, loss_kernel: str = "auto",
                 loss_downsample: int = 1) -> None:
        """``max_steps`` sets the schedule length (default: the trainer's max_steps / estimated steps).

        ``target_supervision``: ``unobserved`` teaches the target map Y_q on unexplored pixels and 0 on
        explored ones (the paper's definition); ``global_mask`` is version 1 (the global term's mask).
        ``all_queries``: in training, supervise the target map for every room class present in each
        sample (each sample passes through the net once per present class) instead of the one sampled q.
        ``lambda_dice``: weight of the optional soft Dice term over the room classes (``predictors.loss``).
        ``tta``: outside training, average the logits over the eight flips and quarter turns of the input
        (``predictors.tta``; the four flips on a non-square input): 8x the inference cost, no retraining.
        ``loss_kernel``: ``auto`` (by precision, `predictors.kernels`), ``fused`` or ``autograd``: the same
        loss values and gradients at different speeds.
        ``loss_downsample`` s > 1: the loss reads the logits averaged over s x s cells against each cell's
        class counts (`predictors.loss.block_bce_dice`), the pixel loss of logits constant over a cell, at
        1/s^2 of its cost; for a network whose logits are a smooth upsampling of a coarse map (PSPNet) the
        difference is second order (``loss_kernel`` does not apply to it). The metrics always read the
        full-resolution logits.
        """
        super().__init__()
        if int(in_channels) < 1:
            raise UserError(f"in_channels: must be >= 1, got {in_channels}")
        if not (math.isfinite(float(lr)) and float(lr) > 0):
            raise UserError(f"lr: must be a finite number > 0, got {lr}")
        if not (0.0 <= float(min_lr) <= float(lr)):
            raise UserError(f"min_lr: must be in [0, lr={lr}], got {min_lr}")
        if not (math.isfinite(float(poly_power)) and float(poly_power) > 0):
            raise UserError(f"poly_power: must be > 0, got {poly_power}")
        if float(weight_decay) < 0:
            raise UserError(f"weight_decay: must be >= 0, got {weight_decay}")
        if max_steps is not None and int(max_steps) < 1:
            raise UserError(f"max_steps: must be >= 1 or null, got {max_steps}")
        if int(metric_tolerance) < 0:
            raise UserError(f"metric_tolerance: must be >= 0, got {metric_tolerance}")
        self.loss_kernel = check_kernel(str(loss_kernel), LOSS_KERNELS, "loss_kernel")
        self.save_hyperparameters(ignore=["class_weights"])
        self._init_loss(supervision, lambda_global, lambda_area, class_weights, target_supervision,
                        lambda_dice, loss_downsample)
        self.all_queries = bool(all_queries)
        self.in_channels = int(in_channels)
        self.channels_last = bool(channels_last)
        self.tta = bool(tta)
        #: Whether validation/test also compute and log the loss (``val/loss``): on for the monitoring
        #: during training, off in the benchmark's final scoring, where it cost a third of the time.
        self.eval_loss = True

        self.val_metrics = ForesightMetrics(tolerance=int(metric_tolerance))
        self.test_metrics = ForesightMetrics(tolerance=int(metric_tolerance))
        self.net = MissingNet(type(self).__name__)  # each subclass assigns its network after this
        self._outputs_checked = False

    def forward(self, x: Tensor, query: Tensor) -> tuple[Tensor, Tensor]:
        """(B,C_in,H,W) float, (B,) long -> global logits (B,10,H,W), target logits (B,1,H,W)."""
        if self.tta and not self.training:
            return dihedral_average(self._net_forward, x, query)
        return self._net_forward(x, query)

    def _net_forward(self, x: Tensor, query: Tensor, pool: int = 1) -> tuple[Tensor, Tensor]:
        """One pass of ``self.net`` (`_call_net`); its outputs' shapes are checked on the first call."""
        return self._checked_once(x, self._call_net(x, query, pool), (x.shape[-2] * pool, x.shape[-1] * pool))

    def _checked_once(self, x: Tensor, out: Any, size: tuple[int, int]) -> Any:
        """``out`` of the net on ``x``, its shapes checked (`check_net_outputs`) on the first call only: the
        contract holds for every later batch of the same net."""
        if not self._outputs_checked:
            check_net_outputs(type(self).__name__, x, out, size)
            self._outputs_checked = True
        return out

    def _call_net(self, x: Tensor, query: Tensor, pool: int = 1, **kwargs: Any) -> tuple[Tensor, Tensor]:
        """``self.net`` on ``x``: an input already pooled by ``pool`` > 1 (`_batch_input`) goes as it is
        (``pooled=True``), a full one through `_net_input` (a net whose ``channels_last`` attribute is true
        converts its input itself, after its own pooling)."""
        if pool > 1:
            return self.net(x, query, pooled=True, **kwargs)
        return self.net(self._net_input(x), query, **kwargs)

    def _net_input(self, x: Tensor) -> Tensor:
        if self.channels_last and not getattr(self.net, "channels_last", False):
            return x.contiguous(memory_format=torch.channels_last)
        return x

    def _cell_forward(self, x: Tensor, query: Tensor, pool: int = 1) -> tuple[Tensor, Tensor]:
        """Training's pass under ``loss_downsample`` s: logits at 1/s of the input's size where the net
        resizes its own output (``out_size``), else at full size (the loss then averages them over cells).
        ``pool`` k > 1: ``x`` is the input already pooled by k (`_batch_input`)."""
        if not getattr(self.net, "accepts_out_size", False):
            return self._net_forward(x, query)
        size = (x.shape[-2] * pool // self.loss_downsample, x.shape[-1] * pool // self.loss_downsample)
        out = self._call_net(x, query, pool, out_size=size)
        check_net_outputs(type(self).__name__, x, out, size)
        return out

    def _batch_input(self, batch: dict[str, Tensor]) -> tuple[Tensor, int]:
        """The net's input for ``batch`` and its pooling k: the input pooled by the net's
        ``input_downsample`` where the batch writes it so itself (``pooled_input``, the datamodule's
        `ExpandedBatch`: the same values, without the full-resolution planes) and the net takes it
        (``accepts_pooled_input``); else ``batch["x"]`` and 1. Test-time augmentation reads ``x``, and so
        does a subclass that overrides ``forward`` (the pooled input goes to the net, not through it)."""
        k = self.input_pooling()
        reader = getattr(batch, "pooled_input", None)
        if k == 1 or reader is None or "x" in batch:
            return batch["x"], 1
        return reader(k), k

    def input_pooling(self) -> int:
        """The k by which the net average-pools its input first, where it may be given that input already
        pooled (`forward_pooled`): its ``input_downsample`` when it ``accepts_pooled_input``, this class
        keeps the base ``forward`` and no test-time augmentation applies; else 1 (the full input)."""
        if not getattr(self.net, "accepts_pooled_input", False) or not self._plain_forward():
            return 1
        return int(getattr(self.net, "input_downsample", 1))

    def _plain_forward(self) -> bool:
        """Whether `forward` is the base one and applies no test-time augmentation: only then may a batch's
        input reach the net in another form (pooled, `input_pooling`; or as observed maps,
        `NonLearnedPredictor`), since TTA and an overridden ``forward`` transform the full input."""
        return not (self.tta and not self.training) and type(self).forward is ForesightPredictor.forward

    def forward_pooled(self, x: Tensor, query: Tensor, pool: int) -> tuple[Tensor, Tensor]:
        """`forward` of the input whose average-pooling by ``pool`` (1, or `input_pooling`) ``x`` already
        is: the same logits, at the full input's size, bit for bit."""
        if pool not in (1, self.input_pooling()):
            raise ValueError(f"forward_pooled: this predictor pools its input by {self.input_pooling()}, "
                             f"not {pool}")
        return self(x, query) if pool == 1 else self._net_forward(x, query, pool)

    def _check_channels(self, channels: int, where: str) -> None:
        if int(channels) != self.in_channels:
            raise UserError(f"{where}: has {channels} input channels but the model was built for "
                            f"in_channels={self.in_channels}; use a checkpoint/model made for this data")

    def setup(self, stage: str) -> None:
        """Check the datamodule's channel count and apply channels_last."""
        dm = getattr(self.trainer, "datamodule", None) if self._trainer is not None else None
        if dm is not None and getattr(dm, "num_channels", None) is not None:
            self._check_channels(dm.num_channels, f"data ({type(dm).__name__}.num_channels)")
        if self.channels_last:
            self.to(memory_format=torch.channels_last)

    def on_save_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        """Record the predictor's class (`stamp_class`): without ``_class_path`` LightningCLI would read the
        stored arguments of ``--ckpt_path`` as options of the base class and refuse them."""
        stamp_class(checkpoint, type(self))

    def on_load_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        """Refuse a checkpoint trained for another channel count with a clear message."""
        hp = checkpoint.get("hyper_parameters") or {}
        if "in_channels" in hp and int(hp["in_channels"]) != self.in_channels:
            raise UserError(f"checkpoint: trained with in_channels={hp['in_channels']} but this model/data "
                            f"has in_channels={self.in_channels}")

    def _forward_batch(self, batch: dict[str, Tensor]) -> tuple[Tensor, Tensor]:
        x, pool = self._batch_input(batch)
        if x.shape[1] != self.in_channels:
            self._check_channels(x.shape[1], "batch x")
        return self.forward_pooled(x, batch["query"], pool)

    def _step(self, batch: dict[str, Tensor]) -> tuple[Tensor, Tensor, dict[str, Tensor]]:
        if self.training and self.loss_downsample > 1:
            x, pool = self._batch_input(batch)
            global_logits, target_logits = self._cell_forward(x, batch["query"], pool)
        else:
            global_logits, target_logits = self._forward_batch(batch)
        counts = getattr(batch, "cell_counts", None)
        if counts is not None and self.loss_downsample > 1:  # the cells' counts, from the packed bytes
            losses = self.compute_loss(global_logits, target_logits, None, None, None,
                                       cell_counts=counts(self.loss_downsample), query=batch["query"])
        else:
            losses = self.compute_loss(global_logits, target_logits, batch["labels"], batch["explored"],
                                       batch["target"], bce_dice=loss_kernel(self.loss_kernel, global_logits))
        return global_logits, target_logits, losses

    def _all_queries_step(self, batch: dict[str, Tensor]) -> dict[str, Tensor]:
        """Loss with one row per (sample, present room class); the global term counts each sample once."""
        labels = batch["labels"].long()
        present = torch.stack([(labels == q).flatten(1).any(dim=1) for q in range(NUM_ROOM_CLASSES)], dim=1)
        present[present.sum(dim=1) == 0, 0] = True  # a sample without rooms still gets its global term
        rows, queries = present.nonzero(as_tuple=True)
        first = torch.ones_like(rows, dtype=torch.bool)
        first[1:] = rows[1:] != rows[:-1]
        x = batch["x"][rows]
        forward = self._cell_forward if self.loss_downsample > 1 else self
        global_logits, target_logits = forward(x, queries)
        target = (labels[rows] == queries.view(-1, 1, 1)).float()
        return self.compute_loss(global_logits, target_logits, labels[rows], batch["explored"][rows], target,
                                 global_rows=first, bce_dice=loss_kernel(self.loss_kernel, global_logits))

    def training_step(self, batch: dict[str, Tensor], batch_idx: int) -> Tensor:
        if self.all_queries:
            losses = self._all_queries_step(batch)
        else:
            _, _, losses = self._step(batch)
        bs = batch["query"].shape[0]
        self.log("train/loss", losses["loss"], on_step=True, on_epoch=False, prog_bar=True, batch_size=bs,
                 sync_dist=True)
        self.log_dict({"train/loss_global": losses["loss_global"], "train/loss_area": losses["loss_area"],
                       "train/loss_dice": losses["loss_dice"]},
                      on_step=True, on_epoch=False, batch_size=bs, sync_dist=True)
        return losses["loss"]

    def _eval_step(self, batch: dict[str, Tensor], stage: str) -> None:
        if self.eval_loss:
            global_logits, target_logits, losses = self._step(batch)
            self.log(f"{stage}/loss", losses["loss"], on_step=False, on_epoch=True, prog_bar=stage == "val",
                     batch_size=batch["query"].shape[0], sync_dist=True)
        else:
            global_logits, target_logits = self._forward_batch(batch)
        metrics = self.val_metrics if stage == "val" else self.test_metrics
        labels = batch.label_bytes() if hasattr(batch, "label_bytes") else batch["labels"]  # the same values
        metrics.update(global_logits.float(), target_logits.float(), labels, batch["explored"],
                       batch["query"], layout=batch.get("layout_index"))  # layouts: for the bootstrap CIs

    def _log_metrics(self, stage: str) -> None:
        metrics = self.val_metrics if stage == "val" else self.test_metrics
        # compute() reduces the sum states across processes, so every rank holds the same values;
        # sync_dist (a mean of equal numbers) only silences Lightning's DDP warning
        values = {f"{stage}/{k}": v.float() for k, v in metrics.compute().items()}
        self.log_dict(values, prog_bar=False, sync_dist=True)
        metrics.reset()

    def validation_step(self, batch: dict[str, Tensor], batch_idx: int) -> None:
        self._eval_step(batch, "val")

    def on_validation_epoch_end(self) -> None:
        self._log_metrics("val")

    def test_step(self, batch: dict[str, Tensor], batch_idx: int) -> None:
        self._eval_step(batch, "test")

    def on_test_epoch_end(self) -> None:
        self._log_metrics("test")

    def predict_step(self, batch: dict[str, Tensor], batch_idx: int,
                     dataloader_idx: int = 0) -> dict[str, Tensor]:
        """Per-sample arrays for writers: ``pred`` (argmax, uint8), ``target_prob`` (sigmoid)."""
        global_logits, target_logits = self(batch["x"], batch["query"])
        return {"pred": global_logits.argmax(dim=1).to(torch.uint8),
                "target_prob": torch.sigmoid(target_logits.float()).squeeze(1)}

    def schedule_steps(self) -> int:
        """Length T of the polynomial schedule: hparams.max_steps, else the trainer's max_steps/estimate."""
        if self.hparams.get("max_steps"):
            return int(self.hparams["max_steps"])
        trainer = self._trainer
        if trainer is not None and trainer.max_steps and trainer.max_steps > 0:
            return int(trainer.max_steps)
        if trainer is not None:
            est = trainer.estimated_stepping_batches
            if math.isfinite(est) and est > 0:
                return int(est)
        raise UserError("max_steps: cannot size the LR schedule; set trainer.max_steps or model max_steps")

    def configure_optimizers(self) -> Any:
        """Adam(lr) with per-iteration polynomial decay (power ``poly_power``) to ``min_lr`` (the paper)."""
        hp = self.hparams
        params = [p for p in self.parameters() if p.requires_grad]
        optimizer = torch.optim.Adam(params, lr=hp.lr, weight_decay=hp.weight_decay)
        total = self.schedule_steps()
        lr, min_lr, power = float(hp.lr), float(hp.min_lr), float(hp.poly_power)
        scheduler = torch.optim.lr_scheduler.LambdaLR(
            optimizer, lambda step: poly_lr_factor(step, total, lr, min_lr, power))
        return {"optimizer": optimizer, "lr_scheduler": {"scheduler": scheduler, "interval": "step",
                                                         "frequency": 1}}


class NonLearnedPredictor(ForesightPredictor):
    """Base of rule-based baselines: no optimiser; ``fit`` only prepares them.

    A baseline estimated from data declares it: ``needs_fitting = True`` and ``fit_baseline(datamodule)``
    (the train split, un-augmented), with ``fitted`` telling whether it has run or a checkpoint restored
    it. ``setup`` fits an unfitted one from the trainer's datamodule (unless a checkpoint is being
    loaded); the benchmark and ``navigate --model NAME --data DIR`` call ``fit_baseline`` themselves.
    ``fit`` runs ``setup("fit")``, one no-op training step, the validation loop, then stops and writes
    ``<ClassName>.ckpt`` into the ModelCheckpoint directory (carrying the baseline's buffers; it becomes
    the callback's best and last checkpoint). ``validate``/``test``/``predict`` work on a fresh instance.
    """

    learned = False
    #: True for baselines that must be estimated from the train split before they predict.
    needs_fitting: bool = False

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.automatic_optimization = False

    @property
    def fitted(self) -> bool:
        """Whether the baseline is ready to predict (always, unless ``needs_fitting``)."""
        return True

    def fit_baseline(self, datamodule: Any) -> None:
        """Estimate the baseline from ``datamodule``'s train split (overridden where ``needs_fitting``)."""
        if self.needs_fitting:
            raise NotImplementedError(f"{type(self).__name__}: needs_fitting is set but fit_baseline is not "
                                      "implemented")

    def _forward_batch(self, batch: dict[str, Tensor]) -> tuple[Tensor, Tensor]:
        """A net with ``forward_observed`` (it reads only each pixel's observed class and the explored mask)
        is given those two maps straight from a batch's packed bytes while its input ``x`` is not written
        (the datamodule's lazy batch): the same logits, without the 14 full-resolution planes that most of
        scoring a baseline's 512 px frame went to. Else, and under test-time augmentation or an overridden
        ``forward``, the input as for any predictor."""
        if "packed" not in batch or "x" in batch or not hasattr(self.net, "forward_observed") \
                or not self._plain_forward():
            return super()._forward_batch(batch)
        explored = batch["explored"]  # the metrics read it too: the lazy batch writes it once
        observed = torch.where(explored, batch["packed"] & LABEL_MASK, OUTSIDE).to(torch.uint8)
        out = self.net.forward_observed(observed, explored, batch["query"])
        return self._checked_once(observed, out, tuple(observed.shape[-2:]))

    def setup(self, stage: str) -> None:
        """Fit an unfitted baseline from the trainer's datamodule (not when a checkpoint restores it)."""
        super().setup(stage)
        trainer = self._trainer
        if not self.needs_fitting or self.fitted or trainer is None or trainer.ckpt_path is not None:
            return
        dm = getattr(trainer, "datamodule", None)
        if dm is not None:
            self.fit_baseline(dm)

    def training_step(self, batch: dict[str, Tensor], batch_idx: int) -> None:
        self.trainer.should_stop = True

    def configure_optimizers(self) -> None:
        return None

    def on_train_end(self) -> None:
        """No optimiser step means ModelCheckpoint never fires: save the prepared baseline once here."""
        trainer = self.trainer
        callback = trainer.checkpoint_callback
        if callback is None or not getattr(callback, "dirpath", None):
            return
        path = str(Path(callback.dirpath) / f"{type(self).__name__}.ckpt")
        trainer.save_checkpoint(path)
        callback.best_model_path = callback.last_model_path = path
