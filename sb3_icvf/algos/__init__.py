"""Offline learners in SB3 form: IQL and CQL on SAC (continuous actions), CQL on QR-DQN (discrete actions)."""

from sb3_icvf.algos.cql_qrdqn import CQLQRDQN
from sb3_icvf.algos.cql_sac import CQLSAC
from sb3_icvf.algos.iql import IQL
from sb3_icvf.algos.offline import DatasetReplayBuffer, OfflineAlgorithmMixin

__all__ = ["CQLQRDQN", "CQLSAC", "IQL", "DatasetReplayBuffer", "OfflineAlgorithmMixin"]
