"""``PredictionWriter``: the callback behind ``semsight-bench predict`` — one .npz and one .png per sample.

Per sample ``<name>.npz`` holds ``completed`` (uint8 (H,W): observed labels where explored,
the prediction elsewhere), ``predicted`` (uint8 raw argmax), ``target_prob`` (float32 P_q),
``labels`` (uint8 ground truth, when the batch has it), ``explored`` (bool), ``query`` (int) and,
when the batch carries it, ``frame`` (int, the recorded-frame index);
``<name>.png`` shows input | completed | ground truth | P_q heatmap | legend.
``<name>`` is ``layout{layout_index:06d}_frame{frame:02d}_q{query}`` when the batch carries those
fields, else ``batch{batch_idx:05d}_{i:02d}_rank{rank}``. ``frame`` is the *recorded*-frame index
(frame k is recorded at step 10(k+1)), not the position within the evaluated frames, so with
``eval_frames: [3, 7]`` the names carry ``frame03`` and ``frame07``; by default predict, like
test, covers recorded frames 0-9.
"""

from __future__ import annotations

import io
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from lightning.pytorch import LightningModule, Trainer
from lightning.pytorch.callbacks import BasePredictionWriter

from semsight_bench import render
from semsight_bench import semantics as sem
from semsight_bench.files import atomic_write_bytes


def _save_npz(path: Path, **arrays: np.ndarray) -> None:
    """A compressed .npz, written atomically (a crash leaves no half-written file), mode as umask gives."""
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    atomic_write_bytes(path, buf.getvalue())


class PredictionWriter(BasePredictionWriter):
    """Writes completed map, target heatmap and ground truth of every predicted sample to ``output_dir``."""

    def __init__(self, output_dir: str = "predictions", write_png: bool = True, png_scale: int = 1) -> None:
        super().__init__(write_interval="batch")
        self.output_dir = Path(output_dir)
        self.write_png = bool(write_png)
        self.png_scale = max(1, int(png_scale))
        self.written = 0

    def write_on_batch_end(self, trainer: Trainer, pl_module: LightningModule, prediction: Any,
                           batch_indices: Sequence[int] | None, batch: Any, batch_idx: int,
                           dataloader_idx: int = 0) -> None:
        self.output_dir.mkdir(parents=True, exist_ok=True)
        pred = prediction["pred"].cpu().numpy()
        prob = prediction["target_prob"].float().cpu().numpy()
        x = batch["x"].float().cpu().numpy()
        query = batch["query"].cpu().numpy()
        explored, labels = _optional(batch, "explored"), _optional(batch, "labels")
        explored = explored.cpu().numpy().astype(bool) if explored is not None else x[:, 3] > 0.5
        labels = labels.cpu().numpy().astype(np.uint8) if labels is not None else None
        named = "layout_index" in batch and "frame" in batch
        for i in range(pred.shape[0]):
            q = int(query[i])
            if named:
                name = f"layout{int(batch['layout_index'][i]):06d}_frame{int(batch['frame'][i]):02d}_q{q}"
            else:
                name = f"batch{batch_idx:05d}_{i:02d}_rank{trainer.global_rank}"
            observed = x[i, 4 : 4 + sem.NUM_CLASSES].argmax(axis=0).astype(np.uint8)  # the observed map
            completed = np.where(explored[i], observed, pred[i]).astype(np.uint8)
            arrays = {"completed": completed, "predicted": pred[i].astype(np.uint8), "target_prob": prob[i],
                      "explored": explored[i], "query": np.int64(q)}
            if labels is not None:
                arrays["labels"] = labels[i]
            if "frame" in batch:
                arrays["frame"] = np.int64(int(batch["frame"][i]))
            _save_npz(self.output_dir / f"{name}.npz", **arrays)
            if self.write_png:
                self._png(self.output_dir / f"{name}.png", observed, explored[i], completed,
                          labels[i] if labels is not None else None, prob[i], q)
            self.written += 1

    def _png(self, path: Path, observed: np.ndarray, explored: np.ndarray, completed: np.ndarray,
             labels: np.ndarray | None, prob: np.ndarray, q: int) -> None:
        up = self.png_scale
        panels = [render.titled(render.upscale(sem.colorize(observed, unknown=~explored), up), "input"),
                  render.titled(render.upscale(sem.colorize(completed), up), "completed")]
        if labels is not None:
            panels.append(render.titled(render.upscale(sem.colorize(labels), up), "ground truth"))
        panels.append(render.titled(render.upscale(render.heatmap(prob), up), f"P({sem.CLASS_NAMES[q]})"))
        panels.append(render.legend(panels[0].shape[0]))
        render.write_png(path, render.hstack(panels))


def _optional(batch: Any, key: str) -> Any:
    """``batch[key]``, or None where the batch has no such key (a lazy `ExpandedBatch` writes its labels
    and explored mask on first access, so ``key in batch`` is not the test)."""
    try:
        return batch[key]
    except KeyError:
        return None
