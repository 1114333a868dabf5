"""The pretrainer's parts, one by one: config resolution, the step sampler, checkpoints (round trip, atomicity,
exact resume), the distributed mechanism's single-process path, and a method written from the base class's
docstring, trained through the loop."""

from __future__ import annotations

import dataclasses
import os
import re
import textwrap
import warnings
from dataclasses import dataclass, field

import numpy as np
import pytest
import torch as th
from stable_baselines3.common.callbacks import BaseCallback
from torch import nn

import sb3_icvf.pretrainer
from sb3_icvf import distributed
from sb3_icvf.checkpoint import REQUIRED_KEYS, load_checkpoint
from sb3_icvf.data import PassiveDataset
from sb3_icvf.methods import make_pretrainer
from sb3_icvf.pretrain import PretrainConfig, Pretrainer, StepSampler, checkpointing
from sb3_icvf.pretrain.config import resolve_config
from sb3_icvf.pretrain.sampling import seed_key, step_generator

SMALL = {"hidden_dims": (16, 8), "batch_size": 16}


def _dataset(n: int = 240, dim: int = 3, episode: int = 40) -> PassiveDataset:
    rng = np.random.default_rng(0)
    obs = np.cumsum(rng.standard_normal((n, dim)).astype(np.float32) * 0.1, axis=0)
    ends = np.zeros(n, dtype=bool)
    ends[episode - 1 :: episode] = True
    return PassiveDataset.from_arrays(obs, ends)


@pytest.fixture(scope="module")
def ds() -> PassiveDataset:
    return _dataset()


# ------------------------------------------------------------------ the docs example: a method in four pieces


def _docstring_example() -> dict:
    """The ``::`` block of :class:`Pretrainer`'s docstring, executed: the method it defines."""
    doc = Pretrainer.__doc__
    block = doc.split("A complete (toy) method::", 1)[1].split("\n\n    ``NextStep(", 1)[0]
    namespace = {"__name__": "pretrain_docs_example", "dataclass": dataclass, "field": field, "np": np, "nn": nn,
                 "PretrainConfig": PretrainConfig, "Pretrainer": Pretrainer}
    # compiled without this file's ``from __future__ import annotations``, as a user's module would be
    exec(compile(textwrap.dedent(block), "<Pretrainer docstring>", "exec", dont_inherit=True), namespace)
    return namespace


@pytest.fixture(scope="module")
def example() -> dict:
    return _docstring_example()


def test_the_docstring_method_trains_logs_checkpoints_and_resumes(example, ds, tmp_path) -> None:
    NextStep = example["NextStep"]
    log_dir = tmp_path / "logs"
    calls = []

    class Count(BaseCallback):
        def _on_step(self) -> bool:
            calls.append(self.model.num_timesteps)
            return True

    model = NextStep(ds, batch_size=16, seed=2, log_dir=log_dir).fit(20, callback=Count(), log_interval=5)
    model.logger.close()
    assert model.num_timesteps == 20 and len(model.loss_history) == 20 and calls == list(range(1, 21))
    assert model.loss_history[-1] < model.loss_history[0]
    header = (log_dir / "progress.csv").read_text().splitlines()[0].split(",")
    assert "train/distance" in header and "train/loss" in header
    assert model.target_network is None and model.features_dim == 8
    assert model.representation(ds.get(np.arange(4))).shape == (4, 8)
    # exact resume: 10 steps, a new object resuming to 20, against the unbroken 20
    path = tmp_path / "next_step.pt"
    NextStep(ds, batch_size=16, seed=2).fit(10, checkpoint_path=path, log_interval=0)
    resumed = NextStep(ds, batch_size=16, seed=2).fit(20, checkpoint_path=path, log_interval=0)
    assert resumed.loss_history == model.loss_history
    for a, b in zip(resumed.network.parameters(), model.network.parameters(), strict=True):
        assert th.equal(a, b)
    loaded = NextStep.load(path, ds)
    assert loaded.num_timesteps == 20 and loaded.config == model.config
    assert load_checkpoint(path, "next_step")["config"] == {
        "features_dim": 8, "learning_rate": 1e-3, "adam_eps": 1e-8, "batch_size": 16, "seed": 2, "augmentation": {}
    }


def test_the_docstring_method_draws_what_it_asks_for(example, ds) -> None:
    model = example["NextStep"](ds, batch_size=16)
    rows, floats, random_rows = model._step_chunk(3)
    assert rows.shape == (32,) and floats.shape == (0, 16) and random_rows is None
    np.testing.assert_array_equal(rows[16:], rows[:16] + 1)  # row block 1 is s + 1 of row block 0
    assert set(rows[:16]) <= set(ds.transition_indices)
    obs, batch_floats = model.sample_batch(3)
    th.testing.assert_close(obs, th.as_tensor(ds.get(rows)))
    assert batch_floats.shape == (0, 16) and batch_floats.dtype == th.float32


# ------------------------------------------------------------------------------------- config


@dataclass
class _Config(PretrainConfig):
    dims: tuple[int, ...] = (4, 2)
    learning_rate: float = 1e-3
    batch_size: int = 8
    seed: int = 0


def test_config_from_presets_dicts_and_overrides() -> None:
    presets = {"big": {"dims": (64, 64), "batch_size": 32}}
    cfg = resolve_config(_Config, presets, "Owner", {"batch_size": 16}, preset="big", seed=3)
    assert cfg == _Config(dims=(64, 64), batch_size=16, seed=3)  # preset < config < keyword overrides
    assert cfg.to_dict() == {"dims": [64, 64], "learning_rate": 1e-3, "batch_size": 16, "seed": 3}
    assert _Config.from_dict(cfg.to_dict()) == _Config(dims=[64, 64], batch_size=16, seed=3)
    assert resolve_config(_Config, presets, "Owner", cfg).to_dict() == cfg.to_dict()
    with pytest.raises(ValueError, match=r"unknown _ config keys \['lr'\]"):
        _Config.from_dict({"lr": 1})
    with pytest.raises(ValueError, match="unknown preset 'small'; valid presets: \\['big'\\]"):
        resolve_config(_Config, presets, "Owner", preset="small")

    @dataclass
    class Other:
        x: int = 0

    with pytest.raises(TypeError, match="Owner takes a _Config or a dict, got Other"):
        resolve_config(_Config, presets, "Owner", Other())


def test_every_method_config_is_a_pretrain_config_that_round_trips(ds) -> None:
    for method in ("icvf", "vip", "cpc", "curl", "apv"):
        model = make_pretrainer(method, ds, SMALL, device="cpu")
        assert isinstance(model.config, PretrainConfig)
        d = model.config.to_dict()
        assert d["hidden_dims"] == [16, 8] and type(model.config).from_dict(d) == model.config
        assert not any(isinstance(v, tuple) for v in d.values())


# ------------------------------------------------------------------------------------- the sampler


def test_step_sampler_draws_once_per_chunk_and_cuts_it_into_the_steps_batches() -> None:
    calls = []

    def draw(chunk: int, n: int):
        calls.append((chunk, n))
        rows = np.arange(2 * n).reshape(2, n) + 1000 * chunk
        floats = np.arange(n, dtype=np.float64)[None] + 1000 * chunk
        return rows, floats, None

    sampler = StepSampler(draw, batch_size=3, chunk_size=4)
    rows, floats, random_rows = sampler(5)  # chunk 1, offset 1
    assert calls == [(1, 12)] and random_rows is None
    np.testing.assert_array_equal(rows, [1003, 1004, 1005, 1015, 1016, 1017])  # [block 0; block 1] of samples 3..5
    np.testing.assert_array_equal(floats, [[1003.0, 1004.0, 1005.0]])
    assert floats.dtype == np.float32
    for step in (4, 6, 7):
        sampler(step)
    assert calls == [(1, 12)]  # one draw serves the chunk's steps
    sampler(0)
    assert calls[-1] == (0, 12)
    again, _, _ = StepSampler(draw, batch_size=3, chunk_size=4)(5)
    np.testing.assert_array_equal(again, rows)  # a pure function of the step
    sampler.reset()
    sampler(0)
    assert calls[-1] == (0, 12) and len(calls) == 4


def test_step_sampler_slices_the_random_rows_of_every_rank() -> None:
    def draw(chunk: int, n: int):
        return np.zeros((1, n), np.int64), np.zeros((0, n)), np.arange(2 * 1 * n).reshape(2, 1, n)

    _, _, rows = StepSampler(draw, batch_size=2, chunk_size=3)(1)
    np.testing.assert_array_equal(rows, [[2, 3], [8, 9]])


def test_seed_streams() -> None:
    assert seed_key(3, 7) == [3, 7] and seed_key(3, 7, rank=1) == [3, 7, 1]
    a = th.rand(4, generator=step_generator([1, 2], th.device("cpu")))
    b = th.rand(4, generator=step_generator([1, 2], th.device("cpu")))
    c = th.rand(4, generator=step_generator([1, 3], th.device("cpu")))
    assert th.equal(a, b) and not th.equal(a, c)


@pytest.mark.parametrize("method", ["icvf", "vip", "cpc", "curl", "apv"])
def test_every_methods_batch_is_its_draw(ds, method: str) -> None:
    model = make_pretrainer(method, ds, SMALL, seed=1, device="cpu")
    rows, floats, _ = model._step_chunk(70)  # chunk 1
    chunk_rows, chunk_floats, _ = model._draw_chunk(1, model.CHUNK * 16)
    np.testing.assert_array_equal(rows.reshape(len(chunk_rows), 16), chunk_rows[:, 6 * 16 : 7 * 16])
    np.testing.assert_array_equal(floats, np.asarray(chunk_floats, np.float32)[:, 6 * 16 : 7 * 16])
    if method != "curl":  # CURL's batch is two augmented views of the rows
        obs, batch_floats = model.sample_batch(70)
        th.testing.assert_close(obs, th.as_tensor(ds.get(rows)))
        th.testing.assert_close(batch_floats, th.as_tensor(floats))


# ------------------------------------------------------------------------------------- checkpoints


@pytest.mark.parametrize("method", ["icvf", "curl", "vip"])
def test_checkpoint_keys_and_round_trip(ds, method: str, tmp_path) -> None:
    model = make_pretrainer(method, ds, SMALL, seed=4, device="cpu").fit(5, log_interval=0)
    path = model.save(tmp_path / "m.pt")
    ckpt = load_checkpoint(path, method)
    expected = {*REQUIRED_KEYS, "optimizer", "num_timesteps", "loss_history", "rng", "distributed"}
    if model.target_network is not None:
        expected.add("target_network")
    assert set(ckpt) == expected
    assert ckpt["distributed"] == {"world_size": 1, "global_batch_size": 16, "sharded": False}
    assert ckpt["loss_history"].dtype == th.float64 and ckpt["num_timesteps"] == 5
    loaded = type(model).load(path, ds, device="cpu")
    for name in model._get_torch_save_params()[0]:
        a, b = getattr(model, name).state_dict(), getattr(loaded, name).state_dict()
        if name == "optimizer":
            a, b = a["state"], b["state"]
            assert all(th.equal(a[k][s], b[k][s]) for k in a for s in a[k])
        else:
            assert all(th.equal(a[k], b[k]) for k in a)
    assert loaded.loss_history == model.loss_history


def test_a_checkpoint_without_target_or_optimizer_restores_the_rest(ds, tmp_path) -> None:
    model = make_pretrainer("icvf", ds, SMALL, seed=4, device="cpu").fit(3, log_interval=0)
    state = model._state()
    del state["target_network"], state["optimizer"]
    fresh = make_pretrainer("icvf", ds, SMALL, seed=9, device="cpu")
    checkpointing.restore(fresh, state, resume=False)
    for a, b in zip(fresh.target_network.parameters(), model.network.parameters(), strict=True):
        assert th.equal(a, b)  # the target starts as the network's copy
    broken = {**model._state(), "network": {"nope": th.zeros(1)}}
    with pytest.raises(ValueError, match="checkpoint weights do not fit"):
        checkpointing.restore(fresh, broken, resume=False)


def test_an_interrupted_save_keeps_the_previous_checkpoint(ds, tmp_path, monkeypatch) -> None:
    model = make_pretrainer("cpc", ds, SMALL, device="cpu").fit(2, log_interval=0)
    path = tmp_path / "c.pt"
    checkpointing.save(model, path)
    before = path.read_bytes()
    model.fit(4, log_interval=0)

    def broken(obj, f, *args, **kwargs):
        f.write(b"half")
        raise OSError("disk full")

    monkeypatch.setattr(th, "save", broken)
    with pytest.raises(OSError, match="disk full"):
        checkpointing.save(model, path)
    monkeypatch.undo()
    assert path.read_bytes() == before and os.listdir(tmp_path) == ["c.pt"]


@pytest.mark.parametrize("method", ["icvf", "vip", "cpc", "curl", "apv"])
def test_resume_is_bit_identical(ds, method: str, tmp_path) -> None:
    """15 steps, then a new object resumes to 30: the losses, weights, target, Adam state and RNG of 30 straight."""
    straight = make_pretrainer(method, ds, SMALL, seed=6, device="cpu").fit(30, log_interval=0)
    rng_straight = th.get_rng_state()
    path = tmp_path / "r.pt"
    make_pretrainer(method, ds, SMALL, seed=6, device="cpu").fit(15, log_interval=0, checkpoint_path=path)
    resumed = make_pretrainer(method, ds, SMALL, seed=6, device="cpu").fit(30, log_interval=0, checkpoint_path=path)
    assert th.equal(th.get_rng_state(), rng_straight)
    assert resumed.loss_history == straight.loss_history
    a, b = straight._state(), resumed._state()
    for name in straight._get_torch_save_params()[0]:
        flat_a = [t for t in _tensors(a[name])]
        flat_b = [t for t in _tensors(b[name])]
        assert len(flat_a) == len(flat_b) and all(th.equal(x, y) for x, y in zip(flat_a, flat_b, strict=True))


def _tensors(obj):
    if isinstance(obj, th.Tensor):
        yield obj
    elif isinstance(obj, dict):
        for key in sorted(obj, key=str):
            yield from _tensors(obj[key])
    elif isinstance(obj, list | tuple):
        for item in obj:
            yield from _tensors(item)


def test_resume_refuses_another_config(ds, tmp_path) -> None:
    path = tmp_path / "r.pt"
    make_pretrainer("vip", ds, SMALL, device="cpu").fit(2, log_interval=0, checkpoint_path=path)
    with pytest.raises(ValueError, match=re.escape("cannot resume: the checkpoint's config differs in ['gamma']")):
        make_pretrainer("vip", ds, SMALL, gamma=0.5, device="cpu").fit(4, checkpoint_path=path)
    with pytest.raises(ValueError, match=r"global batch of 16 \(1 x 16\).*32 \(1 x 32\)"):
        make_pretrainer("vip", ds, {**SMALL, "batch_size": 32}, device="cpu").fit(4, checkpoint_path=path)


# ------------------------------------------------------------------------------------- distributed (one process)


def test_one_process_uses_no_distributed_wrapper(ds) -> None:
    model = make_pretrainer("curl", ds, SMALL, device="cpu")
    assert not model.dist.enabled and model._update_fn() == model.update_loss
    model.fit(2, log_interval=0)
    assert model._ddp is None and model._parallel is None


@pytest.fixture
def world_of_one():
    """A gloo process group of one rank in this process, taken down afterwards."""
    store = th.distributed.HashStore()
    th.distributed.init_process_group("gloo", store=store, rank=0, world_size=1)
    try:
        yield
    finally:
        th.distributed.destroy_process_group()


@pytest.mark.parametrize("method", ["icvf", "apv"])
def test_data_parallel_gives_the_plain_loss_and_gradients(ds, method: str, world_of_one) -> None:
    """The one distributed mechanism, run in a world of one: DDP around the loss changes nothing."""
    plain = make_pretrainer(method, ds, SMALL, seed=8, device="cpu")
    wrapped = make_pretrainer(method, ds, SMALL, seed=8, device="cpu")
    parallel = distributed.DataParallel(wrapped.network, wrapped.update_loss, wrapped.device, wrapped.target_network)
    assert isinstance(parallel.ddp, th.nn.parallel.DistributedDataParallel)
    batch = plain.sample_batch(0)
    th.manual_seed(0)
    loss_a, info_a = plain.update_loss(batch)
    loss_a.backward()
    th.manual_seed(0)
    loss_b, info_b = parallel(batch)
    loss_b.backward()
    assert th.equal(loss_a, loss_b) and info_a.keys() == info_b.keys()
    for p, q in zip(plain.network.parameters(), wrapped.network.parameters(), strict=True):
        assert th.equal(p.grad, q.grad)
    with parallel.no_sync():
        parallel(batch)[0].backward()


def test_the_former_ddp_wrapper_is_deprecated_and_names_the_replacement() -> None:
    for old in ("DDPValues", "ValuesModule"):
        with pytest.warns(DeprecationWarning, match=f"sb3_icvf.distributed.{old} is deprecated; use "
                                                    "sb3_icvf.distributed.DataParallel"):
            assert isinstance(getattr(distributed, old), type)
        assert old not in distributed.__all__
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(AttributeError, match="has no attribute 'no_such_name'"):
            _ = distributed.no_such_name


# ------------------------------------------------------------------------------------- the old module


def test_the_old_module_re_exports_the_parts() -> None:
    import sb3_icvf.pretrain as pretrain
    from sb3_icvf.pretrain import base, config, sampling

    old = sb3_icvf.pretrainer
    assert old.Pretrainer is pretrain.Pretrainer is base.Pretrainer
    assert old.Batch is base.Batch and old.check_method is checkpointing.check_method
    assert old.batch_to_device is sampling.batch_to_device and old.find_cxx_compiler is base.find_cxx_compiler
    assert old.coerce_config_numbers is config.coerce_config_numbers
    assert old.check_mixed_precision is config.check_mixed_precision and old.MIXED_PRECISION == ("no", "bf16")
    for module in (old, pretrain, base, config, sampling, checkpointing):
        assert all(hasattr(module, name) for name in module.__all__)


def test_a_method_needs_its_pieces(ds) -> None:
    @dataclass
    class Cfg(PretrainConfig):
        learning_rate: float = 1e-3
        adam_eps: float = 1e-8
        batch_size: int = 4
        seed: int = 0
        augmentation: dict = dataclasses.field(default_factory=dict)

    class Half(Pretrainer):
        CONFIG_CLASS = Cfg
        BUILDER = staticmethod(lambda config, space: nn.Linear(3, 2))
        USES_TARGET = False

    model = Half(ds, device="cpu")
    with pytest.raises(NotImplementedError):
        model.sample_batch(0)
