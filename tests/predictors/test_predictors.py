"""Predictors: forward shapes, query conditioning, learning, checkpoints, the rule-based baselines."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

import predictors
from predictors import CopyObserved, FrequencyPrior, ObservedOnly, PSPNet, UNet
from semsight_bench.errors import UserError
from semsight_bench.semantics import NUM_CLASSES, OUTSIDE
from tests.helpers import TINY_PSP, SyntheticDataModule, compact_of, synthetic_batch

TINY_UNET = {"encoder_name": "resnet18", "encoder_depth": 3}


def _quiet_trainer(tmp_path, **kwargs):
    from lightning.pytorch import Trainer

    defaults = dict(logger=False, enable_progress_bar=False, enable_model_summary=False,
                    default_root_dir=tmp_path, accelerator="cpu", devices=1)
    return Trainer(**{**defaults, **kwargs})


def test_package_exports_every_predictor_by_name():
    names = set(predictors.available())
    assert {"PSPNet", "UNet", "ObservedOnly", "CopyObserved", "FrequencyPrior"} <= names
    for name in names:
        assert getattr(predictors, name).__name__ == name


@pytest.mark.parametrize("cls, kwargs", [(PSPNet, TINY_PSP), (UNet, TINY_UNET), (ObservedOnly, TINY_PSP),
                                         (CopyObserved, {}), (FrequencyPrior, {})])
def test_forward_shapes(cls, kwargs):
    model = cls(**kwargs).eval()
    batch = synthetic_batch(3, 64)
    if isinstance(model, FrequencyPrior):
        model.fit_prior(batch["labels"].numpy().astype(np.uint8))
    with torch.no_grad():
        g, t = model(batch["x"], batch["query"])
    assert g.shape == (3, NUM_CLASSES, 64, 64) and t.shape == (3, 1, 64, 64)
    assert g.dtype == torch.float32 and torch.isfinite(g).all() and torch.isfinite(t).all()


@pytest.mark.parametrize("cls, kwargs", [(PSPNet, TINY_PSP), (UNet, TINY_UNET)])
def test_film_target_depends_on_query(cls, kwargs):
    model = cls(**kwargs).eval()
    x = synthetic_batch(1, 64)["x"].repeat(6, 1, 1, 1)
    with torch.no_grad():
        g, t = model(x, torch.arange(6))
    assert torch.allclose(g[0], g[5])  # the global head ignores q
    for q in range(1, 6):
        assert not torch.allclose(t[0], t[q], atol=1e-4)


@pytest.mark.parametrize("cls, kwargs", [(PSPNet, TINY_PSP), (UNet, TINY_UNET)])
def test_global_channel_mode_reads_the_q_channel(cls, kwargs):
    model = cls(**kwargs, query_mode="global_channel").eval()
    batch = synthetic_batch(4, 64)
    with torch.no_grad():
        g, t = model(batch["x"], batch["query"])
    for i, q in enumerate(batch["query"].tolist()):
        assert torch.equal(t[i, 0], g[i, q])


def test_observed_only_is_pspnet_on_observed_pixels():
    m = ObservedOnly(**TINY_PSP)
    assert isinstance(m, PSPNet) and m.supervision == "observed"
    with pytest.warns(UserWarning, match="always 'observed'"):
        carried = ObservedOnly(**TINY_PSP, supervision="unexplored")
    assert carried.supervision == "observed" and carried.hparams.supervision == "observed"


def test_input_size_must_divide_the_encoder_stride():
    model = PSPNet(**TINY_PSP).eval()
    with pytest.raises(ValueError, match="divisible by 8"):
        model(torch.zeros(1, 14, 60, 60), torch.zeros(1, dtype=torch.long))


@pytest.mark.parametrize("cls, kwargs", [(PSPNet, {**TINY_PSP, "psp_dropout": 0.0}), (UNet, TINY_UNET)])
def test_training_steps_reduce_loss_on_a_fixed_batch(cls, kwargs):
    torch.manual_seed(0)
    model = cls(**kwargs, lr=2e-3, max_steps=100)
    batch = synthetic_batch(2, 32)
    opt = torch.optim.Adam(model.parameters(), lr=2e-3)
    model.train()
    losses = []
    for _ in range(6):
        g, t = model(batch["x"], batch["query"])
        loss = model.compute_loss(g, t, batch["labels"], batch["explored"], batch["target"])["loss"]
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(loss.item())
    assert losses[-1] < 0.7 * losses[0], losses


def test_checkpoint_roundtrip_and_channel_mismatch(tmp_path):
    torch.manual_seed(0)
    dm = SyntheticDataModule(num_samples=4, batch_size=4)
    model = PSPNet(**TINY_PSP, lambda_area=0.5, class_weights=torch.linspace(0.5, 1.5, 10))
    trainer = _quiet_trainer(tmp_path, max_steps=1, limit_val_batches=0)
    trainer.fit(model, dm)
    path = tmp_path / "m.ckpt"
    trainer.save_checkpoint(path)
    loaded = PSPNet.load_from_checkpoint(path).eval()
    model.eval()
    assert loaded.hparams.lambda_area == 0.5 and loaded.hparams.encoder_name == "resnet18"
    assert torch.allclose(loaded.class_weights, torch.linspace(0.5, 1.5, 10))
    batch = synthetic_batch(2)
    with torch.no_grad():
        a, b = model(batch["x"], batch["query"]), loaded(batch["x"], batch["query"])
    assert torch.equal(a[0], b[0]) and torch.equal(a[1], b[1])
    # a model/data with another channel count refuses the checkpoint with a clear message
    other = PSPNet(**TINY_PSP, in_channels=12)
    dm12 = SyntheticDataModule(num_samples=4, batch_size=4, num_channels=12)
    with pytest.raises(UserError, match="in_channels=14"):
        _quiet_trainer(tmp_path).validate(other, dm12, ckpt_path=path, verbose=False)
    # a 14-channel checkpoint used on 12-channel data fails before running
    with pytest.raises(UserError, match="12 input channels"):
        _quiet_trainer(tmp_path).validate(loaded, dm12, verbose=False)


def test_copy_observed_values_on_hand_made_input():
    x = torch.zeros(1, 14, 8, 8)
    x[0, 3, :, :4] = 1.0  # left half explored
    x[0, 4 + 1, :, :4] = 1.0  # ... as living room
    x[0, 4 + 1, 0, 0] = 0.0
    x[0, 4 + 0, 0, 0] = 1.0  # one bedroom pixel
    model = CopyObserved(confidence=0.9).eval()
    g, t = model(x, torch.tensor([0]))
    pred = g.argmax(1)[0]
    assert pred[0, 0] == 0 and torch.all(pred[1:, :4] == 1) and torch.all(pred[:, 4:] == OUTSIDE)
    p = torch.sigmoid(t[0, 0])
    assert p[0, 0] == pytest.approx(0.9) and torch.allclose(p[1:], torch.full_like(p[1:], 0.1))
    assert torch.allclose(torch.sigmoid(g[0, OUTSIDE, :, 4:]), torch.full((8, 4), 0.9))


def test_frequency_prior_values_on_hand_made_labels(tmp_path):
    maps = [np.zeros((4, 4), np.uint8), np.zeros((4, 4), np.uint8), np.full((4, 4), 2, np.uint8)]
    maps[0][0, 0] = 3
    model = FrequencyPrior(smoothing=1.0, keep_observed=False).eval()
    assert model.fit_prior(iter(maps)) == 3
    prior = model.net.prior
    assert prior.shape == (NUM_CLASSES, 4, 4)
    assert prior[0, 1, 1].item() == pytest.approx((2 + 1) / (3 + 10))
    assert prior[2, 1, 1].item() == pytest.approx((1 + 1) / (3 + 10))
    assert prior[3, 0, 0].item() == pytest.approx((1 + 1) / (3 + 10))
    assert torch.allclose(prior.sum(0), torch.ones(4, 4))
    x = torch.zeros(2, 14, 4, 4)
    g, t = model(x, torch.tensor([0, 2]))
    assert torch.all(g.argmax(1)[0] == 0)
    assert torch.sigmoid(t[0, 0, 1, 1]).item() == pytest.approx(3 / 13, rel=1e-5)
    assert torch.sigmoid(t[1, 0, 1, 1]).item() == pytest.approx(2 / 13, rel=1e-5)
    # keep_observed copies explored pixels
    keep = FrequencyPrior().eval()
    keep.fit_prior(maps)
    x[:, 3, 0, :] = 1.0
    x[:, 4 + 5, 0, :] = 1.0
    g2, _ = keep(x, torch.tensor([0, 2]))
    assert torch.all(g2.argmax(1)[:, 0] == 5) and torch.all(g2.argmax(1)[:, 1:] == 0)
    # checkpoints carry the prior (whose size comes from the data)
    path = tmp_path / "prior.ckpt"
    torch.save({"state_dict": model.state_dict(), "hyper_parameters": dict(model.hparams),
                "pytorch-lightning_version": "2.6.0"}, path)
    again = FrequencyPrior.load_from_checkpoint(path, weights_only=False)
    assert torch.equal(again.net.prior, prior) and again.fitted


def test_frequency_prior_errors():
    model = FrequencyPrior()
    with pytest.raises(UserError, match="not estimated"):
        model(torch.zeros(1, 14, 4, 4), torch.zeros(1, dtype=torch.long))
    with pytest.raises(UserError, match="no training label maps"):
        model.fit_prior([])
    with pytest.raises(UserError, match="shape"):
        model.fit_prior([np.zeros((4, 4), np.uint8), np.zeros((5, 4), np.uint8)])


def test_baselines_validate_test_and_fit(tmp_path):
    dm = SyntheticDataModule(num_samples=4, batch_size=4)
    res = _quiet_trainer(tmp_path).test(CopyObserved(), dm, verbose=False)[0]
    assert {"test/inside/pa", "test/inside/miou", "test/inside/f1_bedroom", "test/canvas/fwiou",
            "test/canvas/sc", "test/canvas/pq_ece", "test/canvas/pq_brier",
            "test/explored_pq_mean"} <= set(res)
    assert res["test/inside/pa"] == 0.0  # CopyObserved predicts outside at every unexplored pixel
    fp = FrequencyPrior()
    trainer = _quiet_trainer(tmp_path, max_steps=5)
    trainer.fit(fp, dm)  # estimates the prior in setup("fit"), no optimiser, writes a checkpoint
    assert fp.fitted and int(fp.net.num_maps) == 4
    ckpt = trainer.checkpoint_callback.best_model_path
    assert ckpt.endswith("FrequencyPrior.ckpt")
    loaded = FrequencyPrior.load_from_checkpoint(ckpt, weights_only=False)
    assert torch.equal(loaded.net.prior, fp.net.prior)
    val = _quiet_trainer(tmp_path).validate(loaded, dm, verbose=False)[0]
    assert 0.0 <= val["val/inside/pa"] <= 1.0


def test_a_new_file_in_the_package_is_discovered(tmp_path, monkeypatch):
    import gc
    import sys

    (tmp_path / "my_pred_for_test.py").write_text(
        "from predictors.copy_observed import CopyObserved\n\n\n"
        "class MyPredForTest(CopyObserved):\n    pass\n"
    )
    monkeypatch.setattr(predictors, "__path__", [*predictors.__path__, str(tmp_path)])
    try:
        found = predictors.registry._discover()
        assert set(found) == {"MyPredForTest"}
        assert issubclass(found["MyPredForTest"], predictors.ForesightPredictor)
    finally:
        sys.modules.pop("predictors.my_pred_for_test", None)
        if hasattr(predictors, "my_pred_for_test"):  # import_module binds the submodule on the package
            delattr(predictors, "my_pred_for_test")
        found = None
        gc.collect()  # drop the class from ForesightPredictor.__subclasses__() (jsonargparse lists them)
    assert "MyPredForTest" not in {c.__name__ for c in predictors.CopyObserved.__subclasses__()}


def test_input_downsample_keeps_the_output_size_and_refuses_bad_values():
    from predictors import PSPNet, UNet

    x, q = torch.zeros(2, 14, 64, 64), torch.tensor([0, 3])
    for model in (PSPNet(encoder_name="resnet18", encoder_depth=3, psp_out_channels=16, input_downsample=2),
                  UNet(encoder_name="resnet18", encoder_depth=3, decoder_channels=[16, 8, 8],
                       input_downsample=2)):
        g, t = model(x, q)
        assert g.shape == (2, 10, 64, 64) and t.shape == (2, 1, 64, 64)
    with pytest.raises(UserError, match="input_downsample"):
        PSPNet(encoder_name="resnet18", encoder_depth=3, input_downsample=0)


def test_channels_last_after_pooling_gives_the_same_logits_as_before_it():
    batch = synthetic_batch(2, 64)
    for cls, kw in ((PSPNet, TINY_PSP), (UNet, {"encoder_name": "resnet18", "encoder_depth": 3,
                                                "decoder_channels": [16, 8, 8]})):
        torch.manual_seed(0)
        model = cls(**kw, input_downsample=2, channels_last=True).eval().to(memory_format=torch.channels_last)
        assert model.net.channels_last  # the net converts its own pooled input
        with torch.no_grad():
            after = model(batch["x"], batch["query"])
            model.net.channels_last = False  # the base converts the full-size input, the net pools it
            before = model(batch["x"], batch["query"])
        for a, b in zip(after, before, strict=True):
            assert torch.equal(a, b), cls.__name__


def test_all_queries_supervises_every_present_room_class():
    from predictors import PSPNet

    torch.manual_seed(0)
    model = PSPNet(encoder_name="resnet18", encoder_depth=3, psp_out_channels=16, all_queries=True)
    labels = torch.full((2, 64, 64), 9, dtype=torch.long)
    # sample 0: 2 rooms, sample 1: 1
    labels[0, :20, :20], labels[0, 30:, 30:], labels[1, 10:30, 10:30] = 0, 3, 2
    explored = torch.zeros(2, 64, 64, dtype=torch.bool)
    explored[:, :8] = True
    batch = {"x": torch.rand(2, 14, 64, 64), "labels": labels, "explored": explored,
             "query": torch.tensor([0, 2]), "target": torch.zeros(2, 64, 64)}
    seen = []
    real_forward = model.net.forward

    def spy(x, query):
        seen.append(query.tolist())
        return real_forward(x, query)

    model.net.forward = spy
    losses = model._all_queries_step(batch)
    assert seen == [[0, 3, 2]]  # one row per (sample, present room class)
    assert torch.isfinite(losses["loss"]) and losses["loss"] > 0
    losses["loss"].backward()


def test_observed_state_and_logits_copy_the_input_planes():
    """The baselines' view of an input: each pixel's observed class (outside where nothing was observed)
    and the explored mask; its copy is +L on that class and -L elsewhere — bit for bit what (2 * onehot -
    1) * L of the input planes gives."""
    from predictors.copy_observed import observed_logits, observed_state

    batch = synthetic_batch(3, 32)
    x, explored = batch["x"], batch["explored"]
    observed, got_explored = observed_state(x)
    assert observed.dtype == torch.uint8 and torch.equal(got_explored, explored)
    assert torch.equal(observed, torch.where(explored, batch["labels"], OUTSIDE).to(torch.uint8))
    logit = math.log(0.99 / 0.01)
    onehot = (x[:, 4:] > 0.5).float()
    onehot[:, OUTSIDE] = torch.where(onehot.sum(dim=1) == 0, 1.0, onehot[:, OUTSIDE])
    got = observed_logits(observed, logit)
    assert got.dtype == torch.float32 and torch.equal(got, (2.0 * onehot - 1.0) * logit)


@pytest.mark.parametrize("name", ["CopyObserved", "FrequencyPrior", "LayoutPrior"])
def test_baselines_read_the_packed_bytes_instead_of_the_input(name):
    """A baseline given a lazy batch reads each pixel's observed class straight from the packed bytes
    (``forward_observed``; the input planes are never written): the logits of its net on the input, bit for
    bit; under test-time augmentation it takes the input."""
    from datamodules.samples import expand_batch

    full = synthetic_batch(4, 64)
    model = getattr(predictors, name)().eval()
    if name == "FrequencyPrior":
        model.fit_prior(full["labels"].numpy().astype(np.uint8))
    elif name == "LayoutPrior":
        model.fit_samples(zip(full["x"].numpy(), full["labels"].numpy(), strict=True))
    compact = compact_of(full)
    with torch.no_grad():
        lazy = expand_batch(compact, lazy_input=True)
        from_packed = model._forward_batch(lazy)
        assert "x" not in lazy
        from_input = model(full["x"], full["query"])
        model.tta = True
        lazy = expand_batch(compact, lazy_input=True)
        model._forward_batch(lazy)
        assert "x" in lazy
    for a, b in zip(from_packed, from_input, strict=True):
        assert a.dtype == b.dtype == torch.float32 and torch.equal(a, b)


def test_loss_on_cells_in_training_and_full_logits_elsewhere():
    """loss_downsample: training's pass asks the net for logits at the cells' size and its loss equals the
    block loss of those logits; outside training the logits stay full size; a net without ``out_size``
    gets its full-size logits averaged over the cells."""
    torch.manual_seed(0)
    model = PSPNet(**{**TINY_PSP, "psp_dropout": 0.0}, loss_downsample=4, lambda_dice=1.0)
    batch = synthetic_batch(2, 64)
    model.train()
    g, t = model._cell_forward(batch["x"], batch["query"])
    assert g.shape == (2, NUM_CLASSES, 16, 16) and t.shape == (2, 1, 16, 16)
    direct = model.compute_loss(g, t, batch["labels"], batch["explored"], batch["target"])
    _, _, losses = model._step(batch)
    assert torch.isfinite(losses["loss"]) and losses["loss"].item() > 0
    assert losses["loss"].item() == pytest.approx(direct["loss"].item(), rel=1e-6)
    model.eval()
    with torch.no_grad():
        full_g, full_t = model(batch["x"], batch["query"])
        assert full_g.shape == (2, NUM_CLASSES, 64, 64)
        pooled = model.compute_loss(full_g, full_t, batch["labels"], batch["explored"], batch["target"])
        cells = model.compute_loss(torch.nn.functional.avg_pool2d(full_g, 4),
                                   torch.nn.functional.avg_pool2d(full_t, 4), batch["labels"],
                                   batch["explored"], batch["target"])
    assert pooled["loss"].item() == pytest.approx(cells["loss"].item(), rel=1e-6)


def test_a_batch_that_pools_its_input_gives_the_logits_and_loss_of_the_full_input():
    """A net that pools its input first reads `ExpandedBatch.pooled_input` (never writing the full-size
    planes): the same logits in evaluation and the same loss on cells in training, bit for bit."""
    from datamodules.samples import expand_batch

    compact = compact_of(synthetic_batch(2, 64))
    torch.manual_seed(0)
    model = PSPNet(**{**TINY_PSP, "psp_dropout": 0.0}, input_downsample=2, loss_downsample=4,
                   channels_last=True)
    model.to(memory_format=torch.channels_last).eval()
    with torch.no_grad():
        lazy = expand_batch(compact, lazy_input=True)
        assert model._batch_input(lazy)[1] == 2
        pooled_out = model._forward_batch(lazy)
        assert "x" not in lazy
        full_out = model._forward_batch(expand_batch(compact))
    for a, b in zip(pooled_out, full_out, strict=True):
        assert a.shape[-2:] == (64, 64) and torch.equal(a, b)
    model.train()
    lazy = expand_batch(compact, lazy_input=True)
    _, _, pooled_loss = model._step(lazy)
    _, _, full_loss = model._step(expand_batch(compact))
    assert "x" not in lazy and torch.equal(pooled_loss["loss"], full_loss["loss"])
    assert "labels" not in lazy and "explored" not in lazy  # the loss read the cells' counts
    model.tta = True
    model.eval()
    assert model._batch_input(expand_batch(compact, lazy_input=True))[1] == 1  # TTA transforms the full input

    class OwnForward(PSPNet):
        def forward(self, x, query):
            return super().forward(x, query)

    own = OwnForward(**TINY_PSP, input_downsample=2)
    assert own._batch_input(expand_batch(compact, lazy_input=True))[1] == 1  # its forward sees every input


def test_frequency_prior_copies_explored_pixels_as_observed_logits_do():
    """One select and one in-place fill give `observed_logits`' values on explored pixels and the prior's
    elsewhere."""
    from predictors.copy_observed import observed_logits, observed_state

    torch.manual_seed(0)
    x = synthetic_batch(3, 16)["x"]
    model = FrequencyPrior()
    model.net.resize_buffer((NUM_CLASSES, 16, 16))
    model.net.prior.copy_(torch.rand(NUM_CLASSES, 16, 16) * 0.8 + 0.1)
    model.net.num_maps.fill_(1)
    g, _ = model.net(x, torch.tensor([0, 1, 2]))
    prior = model.net.prior.clamp(1e-6, 1 - 1e-6)
    expected = torch.where(x[:, 3:4] > 0.5, observed_logits(observed_state(x)[0], model.net.observed_logit),
                           (torch.log(prior) - torch.log1p(-prior))[None])
    assert torch.equal(g, expected)
