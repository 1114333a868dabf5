"""The ICVF pretrainer: loss, training, exact resume, persistence, SB3 logging/callbacks, input errors."""

from __future__ import annotations

import copy
import os

import numpy as np
import pytest
import torch as th
from stable_baselines3.common.callbacks import BaseCallback, CheckpointCallback

from sb3_icvf.data import PassiveDataset
from sb3_icvf.icvf import ICVF, ICVFConfig, icvf_loss

SMALL = {"hidden_dims": (32, 8), "batch_size": 32}


def _vector_dataset(n: int = 240, dim: int = 3, episode: int = 40, seed: int = 0) -> PassiveDataset:
    rng = np.random.default_rng(seed)
    obs = np.cumsum(rng.standard_normal((n, dim)).astype(np.float32) * 0.1, axis=0)
    ends = np.zeros(n, dtype=bool)
    ends[episode - 1 :: episode] = True
    return PassiveDataset.from_arrays(obs, ends)


def _image_dataset(n: int = 48, episode: int = 12) -> PassiveDataset:
    frames = np.random.default_rng(0).integers(0, 256, size=(n, 16, 16, 3), dtype=np.uint8)
    ends = np.zeros(n, dtype=bool)
    ends[episode - 1 :: episode] = True
    return PassiveDataset.from_arrays(frames, ends)


@pytest.fixture(scope="module")
def ds() -> PassiveDataset:
    return _vector_dataset()


@pytest.fixture(scope="module")
def trained(ds: PassiveDataset, tmp_path_factory) -> tuple[ICVF, str]:
    path = str(tmp_path_factory.mktemp("trained") / "icvf.pt")
    model = ICVF(ds, SMALL).fit(12)
    model.save(path)
    return model, path


def _perturbed(module: th.nn.Module, seed: int) -> None:
    g = th.Generator().manual_seed(seed)
    with th.no_grad():
        for p in module.parameters():
            p.add_(0.1 * th.randn(p.shape, generator=g))


# ------------------------------------------------------------------------------------- the loss


@pytest.mark.parametrize("min_q", [True, False])
def test_loss_matches_the_release_formula(ds: PassiveDataset, min_q: bool) -> None:
    model = ICVF(ds, SMALL, min_q=min_q, gamma=0.9, expectile=0.8)
    _perturbed(model.network, 1)
    _perturbed(model.target_network, 2)
    obs, rewards = model.sample_batch()
    loss, info = icvf_loss(model.network, model.target_network, obs, rewards, model.config)
    b = model.config.batch_size
    s, g, z, nxt = obs[:b], obs[b : 2 * b], obs[2 * b : 3 * b], obs[3 * b :]
    r_g, m_g, r_z, m_z = rewards
    with th.no_grad():
        q = r_g + 0.9 * m_g * model.target_network(nxt, g, z)
        next_zz = model.target_network(nxt, z, z)
        next_zz = next_zz.min(0).values if min_q else next_zz.mean(0)
        adv = r_z + 0.9 * m_z * next_zz - model.target_network(s, z, z).mean(0)
        w = th.where(adv >= 0, 0.8, 0.2)
        v = model.network(s, g, z)
        expected = sum((w * (q[i] - v[i]) ** 2).mean() for i in range(2))
    th.testing.assert_close(loss, expected, atol=1e-5, rtol=1e-5)
    th.testing.assert_close(info["adv"], adv.mean(), atol=1e-5, rtol=1e-5)
    loss.backward()
    assert all(p.grad is None for p in model.target_network.parameters())
    assert any(p.grad is not None and p.grad.abs().sum() > 0 for p in model.network.parameters())


def test_no_intent_loss_uses_constant_expectile_weight(ds: PassiveDataset) -> None:
    model = ICVF(ds, SMALL, variant="no_intent", expectile=0.7)
    _perturbed(model.target_network, 3)
    obs, rewards = model.sample_batch()
    loss, info = icvf_loss(model.network, model.target_network, obs, rewards, model.config)
    b = model.config.batch_size
    s, g, z, nxt = obs[:b], obs[b : 2 * b], obs[2 * b : 3 * b], obs[3 * b :]
    with th.no_grad():
        q = rewards[0] + 0.99 * rewards[1] * model.target_network(nxt, g, z)
        v = model.network(s, g, z)
    th.testing.assert_close(loss, (0.7 * (q - v) ** 2).mean(1).sum(), atol=1e-5, rtol=1e-5)
    assert info["adv"] == 0


def test_target_is_polyak_average_of_the_parameters_before_the_step(ds: PassiveDataset) -> None:
    """As the release: ``target <- (1 - tau) target + tau params`` with the params the loss saw."""
    model = ICVF(ds, SMALL, tau=0.5)
    _perturbed(model.target_network, 4)
    params0 = [p.detach().clone() for p in model.network.parameters()]
    target0 = [p.detach().clone() for p in model.target_network.parameters()]
    model.train_step()
    for p0, t0, t1 in zip(params0, target0, model.target_network.parameters(), strict=True):
        th.testing.assert_close(t1, 0.5 * t0 + 0.5 * p0)
    assert any(not th.equal(p0, p1) for p0, p1 in zip(params0, model.network.parameters(), strict=True))


# ------------------------------------------------------------------------------------- training


def test_fit_records_one_loss_per_step(ds: PassiveDataset) -> None:
    model = ICVF(ds, SMALL).fit(25, log_interval=10)
    assert model.num_timesteps == 25
    assert len(model.loss_history) == 25
    assert np.all(np.isfinite(model.loss_history))
    model.fit(30)  # continues to 30 steps in all
    assert model.num_timesteps == 30 and len(model.loss_history) == 30


def test_same_seed_same_losses(ds: PassiveDataset) -> None:
    a = ICVF(ds, SMALL, seed=3).fit(10).loss_history
    b = ICVF(ds, SMALL, seed=3).fit(10).loss_history
    c = ICVF(ds, SMALL, seed=4).fit(10).loss_history
    np.testing.assert_array_equal(a, b)
    assert a != c


def test_resumed_run_gives_identical_losses(ds: PassiveDataset, tmp_path) -> None:
    reference = ICVF(ds, SMALL, seed=1).fit(40)
    path = tmp_path / "run.pt"
    ICVF(ds, SMALL, seed=1).fit(20, checkpoint_path=path)
    resumed = ICVF(ds, SMALL, seed=1).fit(40, checkpoint_path=path)
    assert resumed.num_timesteps == 40
    np.testing.assert_array_equal(resumed.loss_history, reference.loss_history)
    for p, q in zip(resumed.network.parameters(), reference.network.parameters(), strict=True):
        assert th.equal(p, q)
    # the final state was written back
    assert ICVF.load(path, ds).num_timesteps == 40


def test_crash_resumes_from_the_last_periodic_checkpoint(ds: PassiveDataset, tmp_path) -> None:
    reference = ICVF(ds, SMALL, seed=2).fit(30)
    path = tmp_path / "run.pt"

    class Crash(BaseCallback):
        def _on_step(self) -> bool:
            if self.model.num_timesteps == 13:
                raise RuntimeError("simulated crash")
            return True

    with pytest.raises(RuntimeError, match="simulated crash"):
        ICVF(ds, SMALL, seed=2).fit(30, callback=Crash(), checkpoint_path=path, checkpoint_interval=5)
    assert ICVF.load(path, ds).num_timesteps == 10
    resumed = ICVF(ds, SMALL, seed=2).fit(30, checkpoint_path=path, checkpoint_interval=5)
    np.testing.assert_array_equal(resumed.loss_history, reference.loss_history)


def test_resume_with_a_different_config_raises(ds: PassiveDataset, tmp_path) -> None:
    path = tmp_path / "run.pt"
    ICVF(ds, SMALL).fit(5, checkpoint_path=path)
    with pytest.raises(ValueError, match=r"cannot resume.*\['expectile', 'learning_rate'\]"):
        ICVF(ds, SMALL, learning_rate=1e-3, expectile=0.8).fit(10, checkpoint_path=path)


def test_image_dataset_trains(tmp_path) -> None:
    ds = _image_dataset()
    model = ICVF(ds, preset="image", hidden_dims=(32, 8), batch_size=8)
    assert model.config.encoder == "impala" and model.config.learning_rate == 5e-5
    model.fit(3)
    assert len(model.loss_history) == 3 and np.all(np.isfinite(model.loss_history))
    rep = model.representation(ds.get(np.arange(5)))
    assert rep.shape == (5, 8) and rep.dtype == np.float32
    model.save(tmp_path / "img.pt")
    loaded = ICVF.load(tmp_path / "img.pt", ds)
    np.testing.assert_array_equal(loaded.representation(ds.get(np.arange(5))), rep)


# -------------------------------------------------------------------------------- inference, io


def test_representation_shapes(trained: tuple[ICVF, str], ds: PassiveDataset) -> None:
    model, _ = trained
    obs = ds.get(np.arange(10))
    rep = model.representation(obs)
    assert rep.shape == (10, 8) and rep.dtype == np.float32
    single = model.representation(obs[0])
    assert single.shape == (1, 8)
    np.testing.assert_allclose(single[0], rep[0], atol=1e-6)
    np.testing.assert_allclose(model.representation(obs, batch_size=3), rep, atol=1e-6)
    with th.no_grad():
        ref = model.network.representation(th.as_tensor(obs), 1).numpy()
    np.testing.assert_allclose(model.representation(obs, member=1), ref, atol=1e-6)
    with pytest.raises(ValueError, match="do not match the space's"):
        model.representation(np.zeros((4, 5), np.float32))
    assert model.value(obs, obs, obs).shape == (10,)


def test_load_restores_weights_and_step_count(trained: tuple[ICVF, str], ds: PassiveDataset) -> None:
    model, path = trained
    loaded = ICVF.load(path, ds)
    assert loaded.num_timesteps == 12
    assert loaded.config == model.config
    np.testing.assert_array_equal(loaded.loss_history, model.loss_history)
    obs = ds.get(np.arange(20))
    np.testing.assert_array_equal(loaded.representation(obs), model.representation(obs))
    for a, b in zip(loaded.target_network.parameters(), model.target_network.parameters(), strict=True):
        assert th.equal(a, b)
    # without a dataset: inference only
    bare = ICVF.load(path)
    np.testing.assert_array_equal(bare.representation(obs), model.representation(obs))
    with pytest.raises(ValueError, match="no dataset attached"):
        bare.fit(20)
    bare.set_dataset(ds)
    bare.fit(13)
    assert bare.num_timesteps == 13


def test_atomic_save_leaves_no_temp_files(trained: tuple[ICVF, str], tmp_path) -> None:
    model, _ = trained
    path = tmp_path / "sub" / "ckpt.pt"
    model.save(path)
    model.save(path)  # overwrite
    assert sorted(os.listdir(path.parent)) == ["ckpt.pt"]


def test_interrupted_save_keeps_the_old_checkpoint(ds: PassiveDataset, tmp_path, monkeypatch) -> None:
    path = tmp_path / "ckpt.pt"
    model = ICVF(ds, SMALL).fit(5)
    model.save(path)
    before = path.read_bytes()
    model.fit(8)

    def broken_save(obj, f, *args, **kwargs):
        f.write(b"half a checkpoint")
        raise OSError("disk full")

    monkeypatch.setattr(th, "save", broken_save)
    with pytest.raises(OSError, match="disk full"):
        model.save(path)
    monkeypatch.undo()
    assert path.read_bytes() == before
    assert os.listdir(tmp_path) == ["ckpt.pt"]
    assert ICVF.load(path, ds).num_timesteps == 5


# ---------------------------------------------------------------------------- SB3 integration


def test_logger_writes_csv_and_tensorboard(ds: PassiveDataset, tmp_path) -> None:
    log_dir = tmp_path / "logs"
    model = ICVF(ds, SMALL, log_dir=log_dir)
    model.fit(20, log_interval=5)
    model.logger.close()
    lines = (log_dir / "progress.csv").read_text().strip().splitlines()
    header = lines[0].split(",")
    assert "train/loss" in header and "time/total_steps" in header and "train/adv_positive" in header
    assert len(lines) == 1 + 4
    steps = [float(row.split(",")[header.index("time/total_steps")]) for row in lines[1:]]
    assert steps == [5, 10, 15, 20]
    assert any(name.startswith("events.out.tfevents") for name in os.listdir(log_dir))


def test_verbose_prints_the_table(ds: PassiveDataset, capsys) -> None:
    ICVF(ds, SMALL, verbose=1).fit(4, log_interval=2)
    out = capsys.readouterr().out
    assert "train/" in out and "loss" in out and "total_steps" in out


class _Counter(BaseCallback):
    def __init__(self, stop_at: int | None = None) -> None:
        super().__init__()
        self.stop_at = stop_at
        self.steps = 0
        self.started = self.ended = False

    def _on_training_start(self) -> None:
        self.started = True
        assert "total_steps" in self.locals

    def _on_step(self) -> bool:
        self.steps += 1
        assert self.model.num_timesteps == self.steps
        return self.stop_at is None or self.steps < self.stop_at

    def _on_training_end(self) -> None:
        self.ended = True


def test_callback_sees_every_step(ds: PassiveDataset) -> None:
    cb = _Counter()
    model = ICVF(ds, SMALL)
    model.fit(15, callback=cb)
    assert cb.steps == 15 and cb.n_calls == 15
    assert cb.started and cb.ended and cb.model is model


def test_callback_stops_training(ds: PassiveDataset) -> None:
    cb = _Counter(stop_at=6)
    model = ICVF(ds, SMALL).fit(50, callback=[cb])
    assert cb.steps == 6 and model.num_timesteps == 6 and len(model.loss_history) == 6
    assert cb.ended


def test_callable_callback(ds: PassiveDataset) -> None:
    calls = []
    ICVF(ds, SMALL).fit(5, callback=lambda loc, glob: calls.append(loc["self"].num_timesteps) or True)
    assert calls == [1, 2, 3, 4, 5]


@pytest.mark.filterwarnings("ignore:rich is experimental")
def test_progress_bar(ds: PassiveDataset) -> None:
    cb = _Counter()
    model = ICVF(ds, SMALL).fit(7, callback=cb, progress_bar=True)
    assert model.num_timesteps == 7 and cb.steps == 7
    model.fit(9, progress_bar=True)  # a continued run counts only the remaining steps
    assert model.num_timesteps == 9


def test_sb3_checkpoint_callback(ds: PassiveDataset, tmp_path) -> None:
    cb = CheckpointCallback(save_freq=5, save_path=str(tmp_path / "ckpts"), name_prefix="icvf")
    model = ICVF(ds, SMALL).fit(10, callback=cb)
    files = sorted(os.listdir(tmp_path / "ckpts"))
    assert files == ["icvf_10_steps.zip", "icvf_5_steps.zip"]
    first = ICVF.load(tmp_path / "ckpts" / "icvf_5_steps.zip", ds)
    assert first.num_timesteps == 5
    last = ICVF.load(tmp_path / "ckpts" / "icvf_10_steps.zip", ds)
    obs = ds.get(np.arange(6))
    np.testing.assert_array_equal(last.representation(obs), model.representation(obs))


# --------------------------------------------------------------------------------- bad input


@pytest.mark.parametrize("steps", [0, -5, 2.5, "10", True, None])
def test_fit_needs_a_positive_integer(ds: PassiveDataset, steps) -> None:
    with pytest.raises(ValueError, match="total_steps must be a positive integer"):
        ICVF(ds, SMALL).fit(steps)


def test_fit_checkpoint_interval_must_be_positive(ds: PassiveDataset, tmp_path) -> None:
    with pytest.raises(ValueError, match="checkpoint_interval must be positive"):
        ICVF(ds, SMALL).fit(5, checkpoint_path=tmp_path / "c.pt", checkpoint_interval=0)


def test_dataset_shorter_than_a_batch() -> None:
    small = _vector_dataset(n=20, episode=10)
    with pytest.raises(ValueError, match="18 transitions, fewer than one batch of 32"):
        ICVF(small, SMALL).fit(5)


def test_missing_checkpoint(tmp_path) -> None:
    with pytest.raises(FileNotFoundError, match="checkpoint not found"):
        ICVF.load(tmp_path / "nope.pt")


def test_corrupt_checkpoint(tmp_path) -> None:
    path = tmp_path / "corrupt.pt"
    path.write_bytes(np.random.default_rng(0).bytes(4096))
    with pytest.raises(ValueError, match="checkpoint .* is truncated or corrupt"):
        ICVF.load(path)
    foreign = tmp_path / "foreign.pt"
    th.save({"weights": th.zeros(3)}, foreign)
    with pytest.raises(ValueError, match="not an sb3-icvf checkpoint"):
        ICVF.load(foreign)


def test_truncated_checkpoint(trained: tuple[ICVF, str], tmp_path) -> None:
    _, path = trained
    cut = tmp_path / "cut.pt"
    with open(path, "rb") as f:
        data = f.read()
    cut.write_bytes(data[: len(data) // 2])
    with pytest.raises(ValueError, match="checkpoint .* is truncated or corrupt"):
        ICVF.load(cut)


def test_observation_space_mismatch(trained: tuple[ICVF, str], tmp_path) -> None:
    model, path = trained
    other = _vector_dataset(dim=5)
    with pytest.raises(ValueError, match=r"observation space mismatch.*\(3,\).*\(5,\)"):
        ICVF.load(path, other)
    with pytest.raises(ValueError, match="observation space mismatch"):
        ICVF(other, SMALL).fit(20, checkpoint_path=path)
    with pytest.raises(ValueError, match="observation space mismatch"):
        copy.deepcopy(model).set_dataset(_image_dataset())


def test_unknown_config_keys(ds: PassiveDataset) -> None:
    with pytest.raises(ValueError, match="unknown ICVF config keys \\['learning_rat'\\]"):
        ICVF(ds, {"learning_rat": 1e-3})
    with pytest.raises(ValueError, match="hiden_dims"):
        ICVF(ds, hiden_dims=(8,))
    with pytest.raises(ValueError, match="unknown preset 'video'"):
        ICVF(ds, preset="video")


def test_unknown_encoder_and_variant(ds: PassiveDataset) -> None:
    with pytest.raises(ValueError, match="unknown encoder 'resnet'"):
        ICVF(ds, SMALL, encoder="resnet")
    with pytest.raises(ValueError, match="unknown variant 'bilinear'"):
        ICVF(ds, SMALL, variant="bilinear")
    with pytest.raises(ValueError, match="needs channel-first uint8 image"):
        ICVF(ds, SMALL, encoder="impala")


@pytest.mark.parametrize(
    ("override", "match"),
    [
        ({"gamma": 1.0}, "gamma must lie in"),
        ({"expectile": 0.0}, "expectile must lie in"),
        ({"tau": 0.0}, "tau must lie in"),
        ({"learning_rate": -1.0}, "must be positive"),
        ({"batch_size": 0}, "batch_size must be >= 1"),
        ({"hidden_dims": (8, 0)}, "hidden_dims must be positive"),
        ({"ensemble_size": 0}, "ensemble_size must be >= 1"),
    ],
)
def test_bad_config_values(override: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        ICVFConfig(**override)


def test_config_round_trip() -> None:
    cfg = ICVFConfig(hidden_dims=[16, 4], encoder_kwargs={"stack_sizes": (4,)}, encoder="impala")
    assert cfg.hidden_dims == (16, 4)
    assert ICVFConfig.from_dict(cfg.to_dict()) == cfg


def test_needs_dataset_or_space() -> None:
    with pytest.raises(ValueError, match="needs a dataset or an observation_space"):
        ICVF(None, SMALL)
    with pytest.raises(TypeError, match="dataset must be a PassiveDataset"):
        ICVF(np.zeros((10, 3)), SMALL)


def test_mixed_precision_bf16_trains_saves_and_rejects_unknown(tmp_path):
    import torch as th

    from sb3_icvf.pretrainer import batch_to_device

    rng = np.random.default_rng(0)
    ds = PassiveDataset.from_arrays(rng.standard_normal((300, 4)).astype(np.float32), np.r_[np.zeros(299, bool), True])
    runs = {}
    for mode in ("no", "bf16"):
        model = ICVF(ds, hidden_dims=(16, 16), batch_size=16, ensemble_size=1, mixed_precision=mode, device="cpu")
        model.fit(15, log_interval=0)
        runs[mode] = model
    assert np.isfinite(runs["bf16"].loss_history).all()
    # one start and the same batches: bfloat16 matmuls change the losses only by rounding
    np.testing.assert_allclose(runs["bf16"].loss_history, runs["no"].loss_history, rtol=0.05)
    assert next(runs["bf16"].network.parameters()).dtype == th.float32  # weights and Adam stay float32
    runs["bf16"].save(tmp_path / "m.pt")
    assert ICVF.load(tmp_path / "m.pt", device="cpu").config.mixed_precision == "bf16"
    with pytest.raises(ValueError, match="unknown mixed_precision 'fp16'; valid: no, bf16"):
        ICVF(ds, mixed_precision="fp16", device="cpu")
    frames = rng.integers(0, 256, (3, 2, 2), dtype=np.uint8)
    moved = batch_to_device(frames, th.device("cpu"))
    assert moved.dtype == th.uint8 and np.array_equal(moved.numpy(), frames)  # frames travel as uint8


@pytest.mark.slow  # spawns processes or compiles: integration-sized, left to make test
def test_compile_opt_in_matches_eager():
    """compile=True runs the update's forward and backward as one torch.compile graph, with the eager results."""
    rng = np.random.default_rng(1)
    ds = PassiveDataset.from_arrays(rng.standard_normal((200, 3)).astype(np.float32), np.r_[np.zeros(199, bool), True])
    runs = {}
    for flag in (False, True):
        model = ICVF(ds, hidden_dims=(8,), batch_size=8, ensemble_size=1, device="cpu", seed=3, compile=flag)
        model.fit(3, log_interval=0)
        runs[flag] = model
    assert runs[True]._compiled is not None and runs[False]._compiled is None
    np.testing.assert_allclose(runs[True].loss_history, runs[False].loss_history, rtol=1e-4, atol=1e-6)
    for a, b in zip(runs[True].network.parameters(), runs[False].network.parameters(), strict=True):
        np.testing.assert_allclose(a.detach().numpy(), b.detach().numpy(), rtol=1e-4, atol=1e-6)


def test_compile_without_a_compiler_and_cuda_without_a_gpu_are_clear_errors(monkeypatch):
    import torch as th

    from sb3_icvf.pretrain import base

    ds = PassiveDataset.from_arrays(np.zeros((20, 3), np.float32), np.r_[np.zeros(19, bool), True])
    monkeypatch.setattr(base, "find_cxx_compiler", lambda: None)
    with pytest.raises(ValueError, match=r"compile=True\) on CPU needs a C\+\+ compiler"):
        ICVF(ds, hidden_dims=(4,), device="cpu", compile=True)
    ICVF(ds, hidden_dims=(4,), device="cpu")  # without compile nothing is needed
    if not th.cuda.is_available():
        with pytest.raises(ValueError, match="no CUDA GPU is visible"):
            ICVF(ds, hidden_dims=(4,), device="cuda")
