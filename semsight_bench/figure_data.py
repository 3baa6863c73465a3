"""Feed `semsight_bench.figures` from a dataset and a predictor: Fig. 3/4/5 and training curves as PNGs.

Samples are read straight from the test shards and encoded with `semsight_bench.encoding` (the
exact model input), so figures do not depend on the datamodule's batching or augmentation.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from semsight_bench import figures, render
from semsight_bench import semantics as sem
from semsight_bench.dataset import format as fmt
from semsight_bench.encoding import encode_input
from semsight_bench.errors import UserError

FIGURE_KINDS = ("fig3", "fig4", "fig5", "curves")


def _test_shard(data_dir: Path, split: str = "test") -> fmt.ShardData:
    manifest = fmt.load_manifest(data_dir)
    shards = manifest.shards_of(split)
    if not shards:
        raise UserError(f"{data_dir}: no {split} shards")
    return fmt.read_shard(data_dir / shards[0].file, sha256=shards[0].sha256)


def _query_for(labels: np.ndarray, explored: np.ndarray, prefer: int = sem.BEDROOM) -> int:
    """The preferred room class if it has unexplored pixels, else the one with most unexplored pixels."""
    unexplored = np.bincount(labels[~explored], minlength=sem.NUM_CLASSES)[: sem.NUM_ROOM_CLASSES]
    return prefer if unexplored[prefer] > 0 else int(unexplored.argmax())


def predict_maps(model: Any, xs: np.ndarray, queries: Sequence[int]) -> tuple[np.ndarray, np.ndarray]:
    """(argmax labels (B,H,W), target probability (B,H,W)) of a predictor on encoded inputs."""
    import torch  # lazy: torch costs ~4 s; Fig. 3 and the training curves need no model

    device = next((t.device for t in list(model.parameters()) + list(model.buffers())), torch.device("cpu"))
    with torch.inference_mode():
        g, t = model(torch.from_numpy(xs).to(device),
                     torch.as_tensor(list(queries), dtype=torch.long, device=device))
    return (g.argmax(1).cpu().numpy().astype(np.uint8),
            torch.sigmoid(t[:, 0] if t.ndim == 4 else t).float().cpu().numpy())


def _encode(shard: fmt.ShardData, layout: int, frame: int) -> tuple[np.ndarray, np.ndarray]:
    explored = shard.explored_frame(layout, frame)
    x = encode_input(shard.labels[layout], shard.path[layout], int(shard.frame_steps[layout, frame]),
                     explored)
    return x, explored


def fig5_rows(model: Any, shard: fmt.ShardData, samples: int, frame: int = 1) -> list[dict[str, np.ndarray]]:
    """Fig. 5 rows: ``samples`` test layouts at one early frame, query = bedroom where possible."""
    layouts = list(range(min(samples, shard.num_layouts)))
    frame = min(frame, shard.frame_steps.shape[1] - 1)
    enc = [_encode(shard, i, frame) for i in layouts]
    qs = [_query_for(shard.labels[i], e) for i, (_, e) in zip(layouts, enc, strict=True)]
    pred, prob = predict_maps(model, np.stack([x for x, _ in enc]), qs)
    return [{"x": x, "labels": shard.labels[i], "pred_labels": pred[k], "target_prob": prob[k],
             "query": qs[k], "layout_id": str(shard.layout_ids[i]), "step": int(shard.frame_steps[i, frame])}
            for k, (i, (x, _)) in enumerate(zip(layouts, enc, strict=True))]


def fig4_frames(model: Any, shard: fmt.ShardData, layout: int = 0,
                count: int = 6) -> tuple[list[dict[str, Any]], int]:
    """Fig. 4: P_q of one layout at ``count`` frames spread over the episode, one fixed query."""
    nframes = shard.frame_steps.shape[1]
    picks = sorted(set(np.linspace(0, nframes - 1, min(count, nframes)).round().astype(int).tolist()))
    enc = [_encode(shard, layout, f) for f in picks]
    q = _query_for(shard.labels[layout], enc[0][1])
    _, prob = predict_maps(model, np.stack([x for x, _ in enc]), [q] * len(picks))
    frames = [{"x": x, "target_prob": prob[k], "step": int(shard.frame_steps[layout, f])}
              for k, (f, (x, _)) in enumerate(zip(picks, enc, strict=True))]
    return frames, q


def write_figures(out_dir: str | Path, data_dir: str | Path, model: Any | None = None,
                  logs: Mapping[str, str | Path] | None = None, kinds: Sequence[str] = FIGURE_KINDS,
                  samples: int = 3, model_name: str = "model") -> list[Path]:
    """Write the requested figure PNGs into ``out_dir``; returns their paths."""
    unknown = sorted(set(kinds) - set(FIGURE_KINDS))
    if unknown:
        raise UserError(f"--kinds: unknown figure kind(s) {', '.join(unknown)}; known: "
                        f"{', '.join(FIGURE_KINDS)}")
    out_dir, data_dir = Path(out_dir), Path(data_dir)
    shard = _test_shard(data_dir)
    written: list[Path] = []
    if "fig3" in kinds:
        explored = shard.explored_frame(0, 0)
        written.append(render.write_png(out_dir / "fig3_supervision_modes.png",
                                        figures.supervision_figure(shard.labels[0], explored)))
    if model is not None and "fig5" in kinds:
        rows = fig5_rows(model, shard, samples)
        img = figures.prediction_figure(
            rows, title=f"{model_name} on test layouts: input, prediction, ground truth, P_q")
        written.append(render.write_png(out_dir / "fig5_predictions.png", img))
    if model is not None and "fig4" in kinds:
        frames, q = fig4_frames(model, shard)
        written.append(render.write_png(out_dir / "fig4_heatmap_over_time.png",
                                        figures.heatmap_over_time_figure(frames, shard.labels[0], q,
                                                                         layout_id=str(shard.layout_ids[0]))))
    if logs and "curves" in kinds:
        written.append(render.write_png(out_dir / "training_curves.png",
                                        figures.training_curves_figure(logs)))
    return written
