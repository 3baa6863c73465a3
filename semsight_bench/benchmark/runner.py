"""`semsight-bench benchmark`: dataset -> train -> whole-val, then test metrics -> navigation -> report.

Output layout (``--out DIR``)::

    DIR/config.yaml                 the resolved benchmark config
    DIR/data/                       the generated dataset (unless data.dir points elsewhere)
    DIR/runs/<run_id>/run.yaml      resolved model/data/trainer config of one run
    DIR/runs/<run_id>/logs/         CSVLogger metrics.csv and hparams.yaml
    DIR/runs/<run_id>/tb/           TensorBoard events
    DIR/runs/<run_id>/checkpoints/  last.ckpt (periodic, for resuming) and final.ckpt
    DIR/runs/<run_id>/result.json   val_ and test metrics (CIs), training time, fingerprint (written last)
    DIR/navigation/<predictor>.json navigation records + summary (and trajectory PNGs)
    DIR/figures/*.png               Fig. 3/4/5/6-style figures and training curves
    DIR/results.md, DIR/results.csv

Every stage reuses what a previous run finished: the dataset is verified by checksum, a run whose
``result.json`` carries the same fingerprint is not retrained (a result scored under older metrics, or
without the ``val_`` columns, is scored again from its ``final.ckpt``), and an interrupted training
resumes from its ``last.ckpt``.
"""

from __future__ import annotations

import dataclasses
import json
import os
import platform
import shlex
import shutil
import time
from collections.abc import Callable
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import lightning as L
import torch
import yaml
from lightning.pytorch.callbacks import ModelCheckpoint
from lightning.pytorch.loggers import CSVLogger, TensorBoardLogger

from datamodules import ExplorationDataModule
from predictors.base import stamp_class
from predictors.registry import class_path, resolve_predictor_class
from semsight_bench import precision as machine_precision
from semsight_bench.benchmark.config import (
    MAIN_DATA,
    NAV_JOB_KEYS,
    NAV_OWN_KEYS,
    BenchmarkConfig,
    PlainDumper,
    RunSpec,
    check_data_paths,
)
from semsight_bench.benchmark.results import (
    SPLIT_NAMES,
    flat_test_metrics,
    flat_val_metrics,
    navigation_table,
    prediction_tables,
    write_csv,
)
from semsight_bench.dataset.format import atomic_write_bytes, load_manifest
from semsight_bench.dataset.generate import GenerateConfig, generate_dataset
from semsight_bench.errors import UserError
from semsight_bench.floorplans.frame import FrameConfig, frame_of
from semsight_bench.floorplans.procedural import ProceduralConfig
from semsight_bench.floorplans.r2v import iter_r2v
from semsight_bench.floorplans.rplan import list_rplan_files
from semsight_bench.lightning.checkpoint import load_predictor
from semsight_bench.metrics import bootstrap
from semsight_bench.metrics.keys import HEADLINE, PROTOCOL_VERSION, flat_metric_name
from semsight_bench.navigation import NavigationConfig, run_navigation
from semsight_bench.navigation.records import read_results
from semsight_bench.precision import AUTO, PrecisionChoice, resolve_precision
from semsight_bench.sim import SimConfig


@dataclass
class BenchmarkPaths:
    out: Path

    def run_dir(self, run: RunSpec) -> Path:
        return self.out / "runs" / run.run_id

    @property
    def navigation(self) -> Path:
        return self.out / "navigation"

    def stored(self, path: Path) -> str:
        """``path`` as a result file stores it: relative to the output folder when inside it (the folder can
        be moved, and is read from any working directory), else as it is."""
        try:
            return str(path.resolve().relative_to(self.out.resolve()))
        except ValueError:
            return str(path)

    def resolve(self, stored: str) -> Path:
        """A path a result file stores (`stored`), as a path from the working directory."""
        path = Path(stored)
        return path if path.is_absolute() else self.out / path

    @property
    def figures(self) -> Path:
        return self.out / "figures"


def _say(msg: str) -> None:
    print(f"[benchmark {datetime.now().strftime('%H:%M:%S')}] {msg}", flush=True)


def _write_yaml(path: Path, data: Any) -> None:
    atomic_write_bytes(path, yaml.dump(data, Dumper=PlainDumper, sort_keys=False).encode())


def _write_json(path: Path, data: Any) -> None:
    atomic_write_bytes(path, (json.dumps(data, indent=2, default=float) + "\n").encode())


# ------------------------------------------------------------------------------------------- data
def prepare_data(cfg: BenchmarkConfig, paths: BenchmarkPaths, name: str = MAIN_DATA) -> Path:
    """Generate one dataset (``main`` = the ``data`` section in ``DIR/data``, others in ``DIR/data-<name>``,
    unless its ``dir`` says otherwise), or verify and reuse an existing one with the same config."""
    d = cfg.all_data()[name]
    default_dir = paths.out / ("data" if name == MAIN_DATA else f"data-{name}")
    data_dir = Path(d["dir"]) if d.get("dir") else default_dir
    sim = SimConfig.from_dict({**SimConfig().to_dict(), **d["sim"]})
    kwargs: dict[str, Any] = dict(source=d["source"], layouts=d["layouts"], seed=d["seed"],
                                  splits=tuple(d["splits"]), layouts_per_shard=d["layouts_per_shard"],
                                  sim=sim.to_dict(), frame=d["frame"])
    if d["source"] == "procedural":
        kwargs["procedural"] = dataclasses.asdict(ProceduralConfig.from_dict(
            {**dataclasses.asdict(ProceduralConfig()), **d.get("procedural", {})}))
    elif d["source"] == "r2v":
        good, bad, reasons = [], [], []
        for p, result in iter_r2v(d["r2v_dir"], max_extent=FrameConfig.from_dict(d["frame"]).max_extent):
            (bad if isinstance(result, str) else good).append(str(p.resolve()))
            if isinstance(result, str):
                reasons.append(result)
        if not good:
            raise UserError(f"data.r2v_dir {d['r2v_dir']}: no valid R2V files")
        if bad:
            _say(f"dataset: {len(bad)} of {len(good) + len(bad)} R2V files refused and skipped (listed in "
                 "the manifest)")
        kwargs.update(layouts=len(good) if d["layouts"] is None else d["layouts"],
                      r2v_dir=str(Path(d["r2v_dir"]).resolve()), r2v_files=tuple(good),
                      skipped_files=tuple(bad), skip_reasons=tuple(reasons))
    else:
        kwargs["rplan_files"] = tuple(str(p.resolve()) for p in list_rplan_files(d["rplan_dir"]))
    _say(f"dataset: {kwargs['layouts']} {d['source']} layouts -> {data_dir}")
    report = generate_dataset(GenerateConfig(**kwargs), data_dir, workers=d["workers"])
    _say(f"dataset ready ({report.shards_written} shards written, {report.shards_reused} reused, "
         f"{report.seconds:.0f} s)")
    return data_dir


# ------------------------------------------------------------------------------------ train / test
def _datamodule(run: RunSpec, cfg: BenchmarkConfig, data_dir: Path) -> ExplorationDataModule:
    return ExplorationDataModule(data_dir=str(data_dir), seed=run.seed, **cfg.datamodule)


def _trainer(run_dir: Path, trainer_cfg: dict[str, Any], learned: bool):
    callbacks = []
    kwargs = {"enable_model_summary": False, "num_sanity_val_steps": 0, **trainer_cfg}
    if learned:
        every = max(1, int(kwargs.get("max_steps", 1000)) // 4)
        callbacks.append(ModelCheckpoint(dirpath=run_dir / "checkpoints", save_last=True, save_top_k=0,
                                         every_n_train_steps=every))
    return L.Trainer(default_root_dir=str(run_dir),
                     logger=[CSVLogger(str(run_dir), name="logs", version=""),
                             TensorBoardLogger(str(run_dir), name="tb", version="")],
                     callbacks=callbacks, **kwargs)


def resolve_trainer(trainer_cfg: dict[str, Any]) -> tuple[dict[str, Any], PrecisionChoice]:
    """The trainer section with ``precision`` (default ``auto``) resolved into a Lightning value for this
    machine (`semsight_bench.precision`), and the choice with its reason."""
    choice = resolve_precision(trainer_cfg.get("precision", AUTO), trainer_cfg.get("accelerator", AUTO),
                               where="trainer.precision")
    return {**trainer_cfg, "precision": choice.value}, choice


#: result.json keys that describe a run rather than score it (kept when a run is scored again).
RESULT_META_KEYS = ("name", "run_id", "model", "seed", "train_data", "test_data", "supervision",
                    "train_seconds", "precision", "precision_requested", "precision_reason", "machine",
                    "checkpoint", "fingerprint", "metrics_csv")


def evaluation_complete(result: dict[str, Any], test: bool = True) -> bool:
    """Whether a result was scored under the current metrics, whole validation split included (and the test
    split unless ``test`` is false); one that was not is scored again from its checkpoint, not reused."""
    head = flat_metric_name(HEADLINE)
    tested = head in result and f"{head}_ci_low" in result
    return bool(reusable_val_scores(result)) and (tested or not test)


def evaluate(trainer: Any, model: Any, dm: Any, test: bool = True, val: bool = True) -> dict[str, float]:
    """Score a finished model: the WHOLE validation split first (``val_<metric>`` keys, for selection;
    skipped when ``val`` is false, for a result whose validation scores are reused), then the test split
    (``<metric>`` keys with the layout-bootstrap ``_ci_low``/``_ci_high`` bounds; skipped when ``test`` is
    false: a selection run leaves it unread). ``limit_val_batches`` only thins the monitoring during
    training. The loss is not computed (``eval_loss`` off: costly, and no result reads it)."""
    scores: dict[str, float] = {}
    eval_loss, model.eval_loss = getattr(model, "eval_loss", True), False
    try:
        if val:
            loggers, limit = trainer.loggers, trainer.limit_val_batches
            trainer.loggers, trainer.limit_val_batches = [], 1.0  # the curves keep only monitoring points
            try:
                scores = flat_val_metrics((trainer.validate(model, datamodule=dm, verbose=False) or [{}])[0])
            finally:
                trainer.loggers, trainer.limit_val_batches = loggers, limit
        if test:
            scores.update(flat_test_metrics(trainer.test(model, datamodule=dm, verbose=False)[0]))
    finally:
        model.eval_loss = eval_loss
    return {"metrics_version": PROTOCOL_VERSION, **scores}


def reusable_val_scores(result: dict[str, Any]) -> dict[str, Any]:
    """The whole-validation (``val_``) scores of a result scored under the current metrics, else {}: a
    selection run's scores, which the final run of the same config completes with the test split."""
    if result.get("metrics_version") != PROTOCOL_VERSION or f"val_{flat_metric_name(HEADLINE)}" not in result:
        return {}
    return {k: v for k, v in result.items() if k.startswith("val_")}


def _score_checkpoint(run: RunSpec, cfg: BenchmarkConfig, data_dir: Path, checkpoint: Path, model_class: str,
                      root: Path, reused: dict[str, Any]) -> dict[str, Any]:
    """`evaluate` a saved checkpoint of ``run`` on the dataset in ``data_dir`` (no retraining); with
    ``reused`` validation scores (`reusable_val_scores`), only the test split is read and they are kept.
    The Trainer is logger-free, with the run's device, precision and test limits."""
    resolved, _ = resolve_trainer(run.trainer_config(cfg.trainer))
    tcfg = {k: v for k, v in resolved.items() if k.startswith("limit_test") or k in (
        "accelerator", "devices", "precision", "enable_progress_bar")}
    trainer = L.Trainer(logger=False, enable_checkpointing=False, enable_model_summary=False,
                        default_root_dir=str(root), **tcfg)
    model = load_predictor(checkpoint, model_class, device="cpu")
    return {**reused, **evaluate(trainer, model, _datamodule(run, cfg, data_dir), cfg.test, val=not reused)}


def train_and_test(run: RunSpec, cfg: BenchmarkConfig, data_dir: Path,
                   paths: BenchmarkPaths) -> dict[str, Any]:
    """Train (or fit) one run, then score it (whole validation split, then the test split); reuse a finished
    result with the same fingerprint (which holds the resolved precision: a result trained at another
    precision is not reused) when it was scored under the current metrics, else score its checkpoint again."""
    run_dir = paths.run_dir(run)
    trainer_cfg, choice = resolve_trainer(run.trainer_config(cfg.trainer))
    # the resolved precision, not "auto", over both the trainer section and the run's own override
    resolved_run = dataclasses.replace(run, trainer={**run.trainer, "precision": choice.value})
    cls = resolve_predictor_class(run.model_class, f"models: {run.name}: class_path")
    learned = bool(getattr(cls, "learned", True)) and run.train
    fingerprint = resolved_run.fingerprint(cfg.trainer, cfg.datamodule, str(data_dir.resolve()), learned)
    result_path = run_dir / "result.json"
    if result_path.is_file():
        old = json.loads(result_path.read_text())
        if old.get("fingerprint") == fingerprint:
            if evaluation_complete(old, cfg.test):
                _say(f"{run.run_id}: finished earlier, reusing {result_path}")
                return old
            if "checkpoint" in old and paths.resolve(old["checkpoint"]).is_file():
                reused = reusable_val_scores(old)  # a selection run's: only the test split is missing
                _say(f"{run.run_id}: trained earlier, " + ("scoring its test split (its validation scores "
                     "reused)" if reused else "scoring it again (its result predates the metrics)"))
                result = {**{k: old[k] for k in RESULT_META_KEYS if k in old}, **choice.to_dict(),
                          **_score_checkpoint(run, cfg, data_dir, paths.resolve(old["checkpoint"]),
                                              old.get("model", run.model_class), run_dir, reused)}
                _write_json(result_path, result)
                return result
        _say(f"{run.run_id}: config changed since the last run, starting it again")
        shutil.rmtree(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    _write_yaml(run_dir / "run.yaml", {"model": {"class_path": class_path(cls), "init_args": run.init_args},
                                       "data": {"class_path": "datamodules.ExplorationDataModule",
                                                "init_args": {"data_dir": str(data_dir), "seed": run.seed,
                                                              **cfg.datamodule}},
                                       "trainer": trainer_cfg, "seed_everything": run.seed})
    L.seed_everything(run.seed, workers=True, verbose=False)
    dm = _datamodule(run, cfg, data_dir)
    init = {"in_channels": dm.num_channels, **run.init_args}
    if getattr(cls, "learned", True) and "class_weights" not in init:
        init["class_weights"] = [float(w) for w in dm.class_weights]
    model = cls(**init)
    trainer = _trainer(run_dir, trainer_cfg, learned)
    t0 = time.perf_counter()
    final = run_dir / "checkpoints" / "final.ckpt"
    if learned:
        last = run_dir / "checkpoints" / "last.ckpt"
        resume = str(last) if last.is_file() else None
        _say(f"{run.run_id}: training {run.model_class} for {trainer_cfg.get('max_steps')} steps"
             + (f" (resuming from {last})" if resume else ""))
        trainer.fit(model, datamodule=dm, ckpt_path=resume)
    else:
        _say(f"{run.run_id}: non-learned baseline, preparing without training")
        if getattr(model, "needs_fitting", False):
            model.fit_baseline(dm)
    train_seconds = time.perf_counter() - t0
    trainer.strategy.connect(model)
    final.parent.mkdir(parents=True, exist_ok=True)
    trainer.save_checkpoint(str(final)) if learned else _save_plain_checkpoint(model, final)
    _say(f"{run.run_id}: scoring on the whole validation split"
         + (", then on the test split" if cfg.test else ""))
    scores = evaluate(trainer, model, dm, cfg.test)
    result = {"name": run.name, "run_id": run.run_id, "model": run.model_class, "seed": run.seed,
              "train_data": run.train_data, "test_data": run.train_data,
              "supervision": getattr(model, "supervision", run.init_args.get("supervision")),
              "train_seconds": train_seconds if learned else 0.0,
              **choice.to_dict(), "machine": machine_precision.detect_machine().describe(),
              "checkpoint": paths.stored(final), "fingerprint": fingerprint,
              "metrics_csv": paths.stored(run_dir / "logs" / "metrics.csv"), **scores}
    _write_json(result_path, result)
    return result


def cross_test(result: dict[str, Any], run: RunSpec, cfg: BenchmarkConfig, test_name: str, test_dir: Path,
               paths: BenchmarkPaths) -> dict[str, Any]:
    """Score one finished run's checkpoint on another dataset (a cross-source row): its whole validation
    split (``val_`` keys), then its test split unless ``cfg.test`` is false (a selection run, which chooses
    among such rows on validation); reused when ``cross-<name>.json`` carries the same key."""
    path = paths.run_dir(run) / f"cross-{test_name}.json"
    key = {"run": result["fingerprint"], "test_data": str(test_dir.resolve()),
           "metrics_version": PROTOCOL_VERSION, "test": cfg.test}
    name = f"{run.name} (trained on {_dataset_label(cfg, run.train_data)}, tested on " \
           f"{_dataset_label(cfg, test_name)})"
    reused: dict[str, Any] = {}
    if path.is_file():
        old = json.loads(path.read_text())
        if old.get("key") == key:
            return {**old, "name": name}
        if cfg.test and old.get("key") == {**key, "test": False}:  # a selection run's row: add the test split
            reused = reusable_val_scores(old)
    splits = "test split (validation scores reused)" if reused else \
        "validation split" + (" and test split" if cfg.test else "")
    _say(f"{run.run_id}: scoring on the {test_name} {splits} (trained on {run.train_data})")
    scores = _score_checkpoint(run, cfg, test_dir, paths.resolve(result["checkpoint"]), result["model"],
                               paths.run_dir(run), reused)
    row = {"name": name, "run_id": run.run_id,
           "model": run.model_class, "seed": run.seed, "train_data": run.train_data, "test_data": test_name,
           "supervision": result.get("supervision"), "train_seconds": result.get("train_seconds", 0.0),
           "checkpoint": result["checkpoint"], "key": key, **scores}
    _write_json(path, row)
    return row


def _save_plain_checkpoint(model: Any, path: Path) -> None:
    """Checkpoint of a non-learned predictor (its buffers, hyperparameters and class) for navigate/predict."""
    ckpt = {"state_dict": model.state_dict(), "hyper_parameters": dict(model.hparams),
            "pytorch-lightning_version": L.__version__}
    stamp_class(ckpt, type(model))
    tmp = path.with_suffix(".tmp")
    torch.save(ckpt, tmp)
    tmp.replace(path)


# ------------------------------------------------------------------------------------- navigation
def navigate(cfg: BenchmarkConfig, data_dir: Path, paths: BenchmarkPaths,
             results: list[dict[str, Any]]) -> dict[str, Any]:
    """Run the navigation protocol (v2) per listed predictor (first seed) and P_q source, reusing results.

    Calls the library entry `semsight_bench.navigation.run_navigation`. The first job runs every policy
    on a freshly drawn episode list (and renders); later jobs run only `frontier` and `semsight` on the
    same list, so all rows compare the same episodes and each semsight row gets its paired differences
    against frontier. ``pq_sources: [truth]`` adds one job steered by the true target mask (no predictor).
    """
    nav = cfg.navigation
    if not nav:
        return {}
    paths.navigation.mkdir(parents=True, exist_ok=True)
    summaries: dict[str, Any] = {}
    # a listed predictor may be trained on any dataset (cross-source navigation); the default is the first
    # model trained on the main dataset with the paper's supervision
    predictors = nav["predictors"] or [r["name"] for r in results if r.get("supervision") == "unexplored"
                                       and r.get("train_data", MAIN_DATA) == MAIN_DATA][:1]
    jobs = [(p, src) for src in nav["pq_sources"] for p in ([None] if src == "truth" else predictors)] \
        or [(None, "target")]
    options = {k: v for k, v in nav.items() if k not in (*NAV_JOB_KEYS, *NAV_OWN_KEYS)}  # job keys: set below
    # the job runs with the precision as written (its JSON then says why auto resolved as it did); the key
    # holds the resolved value, so a job run on a machine that resolves auto otherwise is not reused
    resolved = resolve_precision(options.get("precision", AUTO), cfg.trainer.get("accelerator", AUTO),
                                 where="navigation.precision").value
    first_out: Path | None = None
    for i, (pred, pq_source) in enumerate(jobs):
        steered = pred is not None or pq_source == "truth"
        policies = [p for p in nav["policies"] if p != "semsight" or steered]
        if i > 0:  # frontier again (cheap, deterministic) so the paired difference is computed per job
            policies = [p for p in policies if p in ("frontier", "semsight")] or policies
        run = next((r for r in results if r["name"] == pred), None) if pred else None
        label = "truth" if pq_source == "truth" else \
            ((pred or "baselines") + (f"-{pq_source}" if pred else "")).replace("[", "-").replace("]", "")
        out = paths.navigation / f"{label}.json"
        config = NavigationConfig.from_dict({
            "episodes": nav["episodes"], "max_steps": nav["max_steps"], "seed": nav["seed"],
            "policies": policies, "pq_source": pq_source, "render": nav["render"] if i == 0 else 0, **options,
        }, "navigation")
        # the resolved config (defaults included), so a changed default re-runs the job
        flat = {**config.to_flat_dict(), "precision": resolved}
        key = {"protocol": 2, "split": nav["split"], "config": flat,
               "ckpt_fingerprint": run["fingerprint"] if run else None}
        stamp = paths.navigation / f"{label}.key.json"
        if not (out.is_file() and stamp.is_file() and json.loads(stamp.read_text()) == key):
            _say(f"navigation: {nav['episodes']} episodes, policies {','.join(policies)}"
                 + (f", predictor {pred}, P_q from its {pq_source} head" if pred else "")
                 + (", P_q = true target mask" if pq_source == "truth" else ""))
            model = load_predictor(paths.resolve(run["checkpoint"]), run["model"], data_dir) \
                if run and "semsight" in policies and pq_source != "truth" else None
            meta = {"ckpt": run["checkpoint"], "model": run["model"]} if run else {}
            run_navigation(data_dir, nav["split"], config, model, first_out, out, meta)
            _write_json(stamp, key)
        first_out = first_out or out
        res = read_results(out)
        paired = res.summary.get("paired_vs_frontier", {})
        semsight = "semsight (P_q: truth)" if pq_source == "truth" else \
            f"semsight ({pred}, P_q: {pq_source} head)"
        for policy, summary in res.summary["policies"].items():
            name = semsight if policy == "semsight" else policy
            diffs = paired.get(policy) or {}
            summaries.setdefault(name, {**summary["overall"],
                                        "paired_steps": diffs.get("steps_difference"),
                                        "paired_steps_to_reach": diffs.get("steps_to_reach_difference"),
                                        "paired_spl": diffs.get("spl_difference")})
    return summaries


# ---------------------------------------------------------------------------------------- driver
def run_benchmark(cfg: BenchmarkConfig, out: str | Path,
                  figures_fn: Callable[..., list[Path]] | None = None) -> Path:
    """Run every stage of the benchmark into ``out``; return the path of results.md.

    ``cfg`` comes validated from `load_config`/`parse_config`; the checks that need this machine (the R2V
    folders, the precision) run here before anything is written.
    """
    t0 = time.perf_counter()
    check_data_paths(cfg)
    _, choice = resolve_trainer(cfg.trainer)
    paths = BenchmarkPaths(Path(out))
    paths.out.mkdir(parents=True, exist_ok=True)
    precision_line = f"{choice.value} ({choice.reason}); {machine_precision.detect_machine().describe()}"
    _say(f"precision: {precision_line}")
    data_dirs = {name: prepare_data(cfg, paths, name) for name in cfg.all_data()}
    _write_yaml(paths.out / "config.yaml", cfg.resolved())  # after the data stage: a failed one writes none
    data_dir = data_dirs[MAIN_DATA]
    runs = cfg.runs()
    results, crossed = [], []
    for k, run in enumerate(runs, 1):
        _say(f"run {k}/{len(runs)}: {run.name} (seed {run.seed})")
        result = train_and_test(run, cfg, data_dirs[run.train_data], paths)
        results.append(result)
        if cfg.cross_test:
            crossed += [cross_test(result, run, cfg, name, d, paths) for name, d in data_dirs.items()
                        if name != run.train_data]
    main_results = [r for r in results if r.get("train_data", MAIN_DATA) == MAIN_DATA]
    nav = navigate(cfg, data_dir, paths, results)
    figs: list[Path] = []
    if cfg.figures.get("enabled", True) and figures_fn is not None:
        _say("figures")
        figs = figures_fn(cfg, data_dir, paths, main_results)
    csv_rows = [{k: v for k, v in r.items() if k not in ("fingerprint", "key")} for r in results + crossed]
    split = "test" if cfg.test else "val"
    write_csv(paths.out / "results.csv", csv_rows)
    md = [f"# Benchmark results: {cfg.name}", "",
          f"- command: `semsight-bench benchmark --config {cfg.source_path} --out {paths.out}"
          + "".join(f" --set {shlex.quote(item)}" for item in cfg.overrides) + "`",
          f"- finished: {datetime.now(timezone.utc).strftime('%Y-%m-%d %H:%M UTC')}; this invocation took "
          f"{time.perf_counter() - t0:.0f} s (stages finished by an earlier invocation were reused)",
          f"- machine: {platform.machine()}, {platform.system()}, Python {platform.python_version()}, "
          + (f"GPU {torch.cuda.get_device_name(0)}" if torch.cuda.is_available()
             else f"CPU only, {os.cpu_count()} cores, torch {torch.__version__}"),
          f"- precision: {precision_line}",
          *[f"- data `{name}`: {_data_text(cfg.all_data()[name], d)}" for name, d in data_dirs.items()],
          f"- metrics (version {PROTOCOL_VERSION}) on the first 10 recorded frames of each split: "
          + ("the test split in the tables, the whole validation split in the val_ columns of results.csv"
             if cfg.test else "a selection run: the whole validation split in the tables (the test split "
             "is unread)")
          + f"; 95% CIs by bootstrap over layouts ({bootstrap.DRAWS} draws, seed {bootstrap.SEED}); ± = std "
          "over seeds", "",
          prediction_tables([_in_source_row(r) for r in results], split)]
    if crossed:
        md += [f"## Cross-source: each model scored on the other datasets' {SPLIT_NAMES[split]} splits", "",
               prediction_tables(crossed, split)]
    if nav:
        md.append(navigation_table(nav, cfg.navigation["split"]))
    if figs:
        md += ["### Figures", ""] + [f"![{p.stem}](figures/{p.name})" for p in figs] + [""]
    atomic_write_bytes(paths.out / "results.md", "\n".join(md).encode())
    _say(f"done: {paths.out / 'results.md'}")
    return paths.out / "results.md"


def _dataset_label(cfg: BenchmarkConfig, name: str) -> str:
    """A dataset as the tables name it: ``main`` (the ``data`` section) with its source, others by name."""
    return f"{MAIN_DATA} ({cfg.data['source']})" if name == MAIN_DATA else name


def _in_source_row(result: dict[str, Any]) -> dict[str, Any]:
    """A result row for results.md, naming its dataset when it is not the main one."""
    data = result.get("train_data", MAIN_DATA)
    return result if data == MAIN_DATA else {**result,
                                             "name": f"{result['name']} (trained and tested on {data})"}


def _data_text(d: dict[str, Any], data_dir: Path) -> str:
    """One line on a dataset: its size and source as the manifest records them."""
    manifest = load_manifest(data_dir)
    counts = {s: sum(int(x.layouts) for x in manifest.shards_of(s)) for s in ("train", "val", "test")}
    gen = manifest.config.get("procedural", {}).get("preset") if d["source"] == "procedural" else None
    frame = frame_of(manifest.config)
    return (f"{sum(counts.values())} {d['source']}{f' ({gen})' if gen else ''} layouts "
            f"({counts['train']} train / {counts['val']} val / {counts['test']} test, seed {d['seed']}), "
            f"sensor range {manifest.config.get('sim', {}).get('range_px')} px, "
            f"{frame.kind} frame on a {frame.canvas} px canvas"
            + (f", placements jittered by up to {frame.jitter} px" if frame.jitter else ""))
