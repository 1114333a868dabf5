"""Paired arms: within a seed, IQL's and CQLSAC's heads start from the same parameters whatever extractor
an arm uses (none, a pretrained phi in V only, a shared one), wherever the heads' shapes match.

Each component is initialised on its own seeded RNG (``ComponentRNG``), so the draws an extractor takes
(a pretrained network builds, then loads, its weights) shift no head. Pendulum-v1: obs Box(3,), so the
default (flatten) extractor has 3 features; the pretrained checkpoints have 8 features, or 3 to match it.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

from sb3_icvf.algos import CQLSAC, IQL
from sb3_icvf.algos.iql.policies import ComponentRNG
from sb3_icvf.data import PassiveDataset
from sb3_icvf.extractor import PretrainedFeaturesExtractor, pretrained_policy_kwargs
from sb3_icvf.icvf import ICVF

ENV_ID = "Pendulum-v1"
OBS_DIM = 3
NET_ARCH = [32, 32]
IQL_HEADS = ("value_net", "q_net", "q_net_target", "actor_net", "log_std")
CQL_HEADS = ("actor.latent_pi", "actor.mu", "actor.log_std", "critic.qf0", "critic.qf1",
             "critic_target.qf0", "critic_target.qf1")


class LinearExtractor(BaseFeaturesExtractor):
    """A default extractor with parameters (SB3's FlattenExtractor has none), 8 features."""

    def __init__(self, observation_space: spaces.Box, features_dim: int = 8) -> None:
        super().__init__(observation_space, features_dim)
        self.linear = th.nn.Linear(int(np.prod(observation_space.shape)), features_dim)

    def forward(self, observations: th.Tensor) -> th.Tensor:
        return th.relu(self.linear(observations.flatten(1)))


@pytest.fixture(scope="module")
def checkpoints(tmp_path_factory) -> dict[int, str]:
    """Tiny pretrained ICVFs on Pendulum-shaped states, by features_dim (8, and 3 = the flatten extractor's)."""
    folder = tmp_path_factory.mktemp("paired")
    obs = (np.random.default_rng(0).standard_normal((160, OBS_DIM)) * 0.2).astype(np.float32)
    ends = np.zeros(len(obs), dtype=bool)
    ends[39::40] = True
    data = PassiveDataset.from_arrays(obs, ends)
    return {
        dim: str(ICVF(data, hidden_dims=(16, dim), batch_size=32).fit(3).save(folder / f"icvf{dim}.pt"))
        for dim in (8, OBS_DIM)
    }


def pretrained(checkpoint: str, **policy_kwargs: Any) -> dict[str, Any]:
    return pretrained_policy_kwargs(checkpoint, freeze=True, **policy_kwargs)


def make_iql(policy_kwargs: dict | None = None, seed: int = 0) -> IQL:
    pk = {"net_arch": NET_ARCH, "actor": "gaussian", **(policy_kwargs or {})}
    return IQL("MlpPolicy", gym.make(ENV_ID), policy_kwargs=pk, seed=seed, device="cpu")


def make_cql(policy_kwargs: dict | None = None, seed: int = 0) -> CQLSAC:
    pk = {"net_arch": NET_ARCH, **(policy_kwargs or {})}
    return CQLSAC("MlpPolicy", gym.make(ENV_ID), policy_kwargs=pk, seed=seed, device="cpu")


def heads(model: IQL | CQLSAC) -> dict[str, dict[str, th.Tensor]]:
    """Every head's tensors, by head name (no extractor)."""
    p = model.policy
    if isinstance(model, IQL):
        out = {name: getattr(p, name).state_dict() for name in IQL_HEADS if name != "log_std"}
        out["log_std"] = {"": p.log_std.detach()}
        return out
    return {name: p.get_submodule(name).state_dict() for name in CQL_HEADS}


def compare(a: IQL | CQLSAC, b: IQL | CQLSAC) -> tuple[set[str], set[str], set[str]]:
    """The heads of two models split into (bit-identical, differently shaped, same shapes but other values)."""
    same, shaped, valued = set(), set(), set()
    ha, hb = heads(a), heads(b)
    for name in ha:
        ta, tb = ha[name], hb[name]
        assert ta.keys() == tb.keys(), name
        if any(ta[k].shape != tb[k].shape for k in ta):
            shaped.add(name)
        elif all(th.equal(ta[k], tb[k]) for k in ta):
            same.add(name)
        else:
            valued.add(name)
    return same, shaped, valued


def same_tensors(a: th.nn.Module, b: th.nn.Module) -> bool:
    sa, sb = a.state_dict(), b.state_dict()
    return sa.keys() == sb.keys() and all(th.equal(sa[k], sb[k]) for k in sa)


def rng_after(make: Any, policy_kwargs: dict | None) -> th.Tensor:
    """Torch's global RNG state right after a model (and so its policy) is built."""
    make(policy_kwargs)
    return th.random.get_rng_state()


# ------------------------------------------------------------------------------------------------ IQL


def test_iql_pretrained_v_leaves_actor_and_q_as_in_the_none_arm(checkpoints):
    none = make_iql()
    v_only = make_iql(pretrained(checkpoints[8]))
    assert isinstance(v_only.policy.vf_features_extractor, PretrainedFeaturesExtractor)
    same, shaped, valued = compare(none, v_only)
    assert same == {"q_net", "q_net_target", "actor_net", "log_std"}
    assert shaped == {"value_net"}  # 3 inputs against 8: V alone may differ
    assert not valued


def test_iql_default_extractors_and_v_are_identical_when_only_v_extractor_differs(checkpoints):
    """Q's and the actor's own (default) extractors are paired too, and so is V when its input size matches."""
    common = {"default_features_extractor_class": LinearExtractor}
    plain = make_iql({"features_extractor_class": LinearExtractor, **common})
    v_only = make_iql(pretrained(checkpoints[8], **common))
    pa, pb = plain.policy, v_only.policy
    n_params = [sum(t.numel() for t in p.vf_features_extractor.parameters()) for p in (pa, pb)]
    assert n_params[0] != n_params[1]  # the two V extractors draw very different amounts
    assert same_tensors(pa.qf_features_extractor, pb.qf_features_extractor)
    assert same_tensors(pa.pi_features_extractor, pb.pi_features_extractor)
    assert not same_tensors(pa.qf_features_extractor, pa.pi_features_extractor)  # each has its own seed
    same, shaped, valued = compare(plain, v_only)
    assert same == set(IQL_HEADS) and not shaped and not valued  # V's head too: 8 features in both arms


def test_iql_shared_extractor_of_another_size_pairs_the_heads_whose_shapes_match(checkpoints):
    none = make_iql()
    shared = make_iql(pretrained(checkpoints[8], share_features_extractor=True))
    same, shaped, valued = compare(none, shared)
    # every MLP reads 8 features instead of 3: only the actor's log-std keeps its shape
    assert shaped == {"value_net", "q_net", "q_net_target", "actor_net"}
    assert same == {"log_std"} and not valued
    # against the V-only placement of the same checkpoint, V's head matches, Q's and the actor's do not
    v_only = make_iql(pretrained(checkpoints[8]))
    same, shaped, valued = compare(v_only, shared)
    assert same == {"value_net", "log_std"}
    assert shaped == {"q_net", "q_net_target", "actor_net"}
    assert not valued


def test_iql_shared_extractor_of_the_same_size_pairs_every_head(checkpoints):
    shared = make_iql(pretrained(checkpoints[OBS_DIM], share_features_extractor=True))
    assert shared.policy.qf_features_extractor is shared.policy.vf_features_extractor
    same, shaped, valued = compare(make_iql(), shared)
    assert same == set(IQL_HEADS) and not shaped and not valued


def each(checkpoint: str, freeze: bool = False) -> dict[str, Any]:
    """phi for V, and a copy of it as Q's and the actor's own extractors (the swap's placement ``each``)."""
    pk = pretrained_policy_kwargs(checkpoint, freeze=freeze)
    return {**pk, "default_features_extractor_class": pk["features_extractor_class"],
            "default_features_extractor_kwargs": pk["features_extractor_kwargs"]}


def test_iql_copy_of_phi_in_every_network_pairs_the_heads_and_trains_apart(checkpoints, tmp_path):
    """default_features_extractor_kwargs: each of V, Q and the actor starts from its own copy of phi, the heads
    as in the none arm (same input size), the actor's loss moving only the actor's copy; save/load keeps it."""
    model = make_iql(each(checkpoints[OBS_DIM]))
    p = model.policy
    copies = [p.vf_features_extractor, p.qf_features_extractor, p.pi_features_extractor]
    assert all(isinstance(c, PretrainedFeaturesExtractor) for c in copies)
    assert len({id(c) for c in copies}) == 3 and len({id(t) for c in copies for t in c.parameters()}) == sum(
        len(list(c.parameters())) for c in copies)  # three modules, no tensor shared
    assert same_tensors(copies[0], copies[1]) and same_tensors(copies[0], copies[2])  # all phi
    same, shaped, valued = compare(make_iql(), model)
    assert same == set(IQL_HEADS) and not shaped and not valued
    obs = th.as_tensor(np.random.default_rng(2).uniform(-1, 1, (8, OBS_DIM)), dtype=th.float32)
    p.actor_mean(obs).pow(2).sum().backward()
    assert all(t.grad is not None for t in copies[2].parameters())
    assert all(t.grad is None for c in copies[:2] for t in c.parameters())
    model.save(tmp_path / "each")
    loaded = IQL.load(tmp_path / "each", device="cpu").policy
    assert loaded.default_features_extractor_class is PretrainedFeaturesExtractor
    assert isinstance(loaded.pi_features_extractor, PretrainedFeaturesExtractor)
    assert same_tensors(loaded.pi_features_extractor, copies[2])
    frozen = make_iql(each(checkpoints[OBS_DIM], freeze=True)).policy
    assert not any(t.requires_grad for c in (frozen.qf_features_extractor, frozen.pi_features_extractor)
                   for t in c.parameters())


def test_iql_frozen_copies_learn_what_one_frozen_shared_encoder_learns(checkpoints):
    """Frozen, a copy of phi in every network and one phi shared by all three are the same learner: the same
    heads after the same updates (the shared one computes the features once a batch)."""
    from sb3_icvf.data import OfflineDataset

    rng = np.random.default_rng(0)
    n = 96
    ends = np.zeros(n + 1, dtype=bool)
    ends[-1] = True
    data = OfflineDataset.from_arrays(
        rng.uniform(-1, 1, (n + 1, OBS_DIM)).astype(np.float32), rng.uniform(-2, 2, (n, 1)).astype(np.float32),
        rng.standard_normal(n).astype(np.float32), np.zeros(n, bool), episode_ends=ends)
    models = []
    for pk in (each(checkpoints[OBS_DIM], freeze=True),
               pretrained(checkpoints[OBS_DIM], share_features_extractor=True)):
        model = IQL("MlpPolicy", gym.make(ENV_ID), dataset=data, batch_size=16, seed=0, device="cpu",
                    policy_kwargs={"net_arch": NET_ARCH, "actor": "gaussian", **pk})
        models.append(model.learn(5))
    for (name, a), (_, b) in zip(heads(models[0]).items(), heads(models[1]).items(), strict=True):
        assert all(th.allclose(a[k], b[k], atol=1e-6) for k in a), name
    untrained = make_iql(each(checkpoints[OBS_DIM], freeze=True))
    assert not same_tensors(untrained.policy.actor_net, models[0].policy.actor_net)  # the updates moved the heads


def test_iql_rng_after_the_build_does_not_depend_on_the_extractor(checkpoints):
    states = [
        rng_after(make_iql, pk)
        for pk in (None, pretrained(checkpoints[8]), pretrained(checkpoints[8], share_features_extractor=True))
    ]
    assert all(th.equal(states[0], s) for s in states[1:])


def test_iql_different_seeds_give_different_heads():
    same, shaped, valued = compare(make_iql(seed=0), make_iql(seed=1))
    assert same == {"log_std"}  # zeros whatever the seed
    assert valued == {"value_net", "q_net", "q_net_target", "actor_net"} and not shaped
    again, _, _ = compare(make_iql(seed=1), make_iql(seed=1))
    assert again == set(IQL_HEADS)


def test_iql_save_load_round_trip_predicts_the_same(checkpoints, tmp_path):
    model = make_iql(pretrained(checkpoints[8]))
    model.save(tmp_path / "iql")
    loaded = IQL.load(tmp_path / "iql", device="cpu")
    for key, value in model.policy.state_dict().items():
        assert th.equal(value, loaded.policy.state_dict()[key]), key
    obs = np.random.default_rng(1).uniform(-1, 1, (8, OBS_DIM)).astype(np.float32)
    np.testing.assert_array_equal(model.predict(obs, deterministic=True)[0], loaded.predict(obs, deterministic=True)[0])


# --------------------------------------------------------------------------------------------- CQLSAC


@pytest.mark.parametrize("share", [False, True], ids=["separate", "shared"])
def test_cqlsac_pretrained_extractor_of_the_same_size_pairs_every_head(checkpoints, share):
    none = make_cql()
    arm = make_cql(pretrained(checkpoints[OBS_DIM], share_features_extractor=share))
    assert isinstance(arm.critic.features_extractor, PretrainedFeaturesExtractor)
    assert (arm.actor.features_extractor is arm.critic.features_extractor) is share
    same, shaped, valued = compare(none, arm)
    assert same == set(CQL_HEADS) and not shaped and not valued


def test_cqlsac_extractor_of_another_size_pairs_the_heads_whose_shapes_match(checkpoints):
    none = make_cql()
    shared = make_cql(pretrained(checkpoints[8], share_features_extractor=True))
    same, shaped, valued = compare(none, shared)
    # the actor's MLP and the Q heads read 8 features instead of 3; its mean and log-std layers read the MLP
    assert shaped == {"actor.latent_pi", "critic.qf0", "critic.qf1", "critic_target.qf0", "critic_target.qf1"}
    assert same == {"actor.mu", "actor.log_std"} and not valued


def test_cqlsac_rng_after_the_build_does_not_depend_on_the_extractor(checkpoints):
    states = [
        rng_after(make_cql, pk)
        for pk in (None, pretrained(checkpoints[8]), pretrained(checkpoints[8], share_features_extractor=True))
    ]
    assert all(th.equal(states[0], s) for s in states[1:])


def test_cqlsac_different_seeds_give_different_heads():
    same, shaped, valued = compare(make_cql(seed=0), make_cql(seed=1))
    assert not same and not shaped and valued == set(CQL_HEADS)
    again, _, _ = compare(make_cql(seed=1), make_cql(seed=1))
    assert again == set(CQL_HEADS)


def test_cqlsac_heads_are_distinct_within_a_model():
    """Each Q head has its own seed: the twin critics do not start equal."""
    p = make_cql().policy
    assert not same_tensors(p.critic.qf0, p.critic.qf1)
    assert same_tensors(p.critic.qf0, p.critic_target.qf0)  # the target starts as a copy


def test_cqlsac_save_load_round_trip_predicts_the_same(checkpoints, tmp_path):
    model = make_cql(pretrained(checkpoints[8], share_features_extractor=True))
    model.save(tmp_path / "cql")
    loaded = CQLSAC.load(tmp_path / "cql", device="cpu")
    for key, value in model.policy.state_dict().items():
        assert th.equal(value, loaded.policy.state_dict()[key]), key
    obs = np.random.default_rng(1).uniform(-1, 1, (8, OBS_DIM)).astype(np.float32)
    np.testing.assert_array_equal(model.predict(obs, deterministic=True)[0], loaded.predict(obs, deterministic=True)[0])


# ------------------------------------------------------------------------------------------ the helper


def test_component_rng_seeds_by_name_and_restores_the_global_rng():
    th.manual_seed(0)
    rng = ComponentRNG()
    state = th.random.get_rng_state()
    with rng("a"):
        a = th.rand(4)
    with rng("b"):
        th.rand(1000)  # a component drawing more shifts nothing after it
    with rng("a"):
        assert th.equal(th.rand(4), a)
    assert th.equal(th.random.get_rng_state(), state)
    assert rng.seed("a") != rng.seed("b")
    th.manual_seed(0)
    assert ComponentRNG().seed("a") == rng.seed("a")
