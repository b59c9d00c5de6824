"""Risk of the moving crowd: collision cone, time to collision, collision probability, top-K."""

from risknav.risk.cone import in_collision_cone, time_to_collision
from risknav.risk.probability import CollisionProbability, collision_probability
from risknav.risk.topk import nearest_k_indices, top_k_indices

__all__ = [
    "CollisionProbability",
    "collision_probability",
    "in_collision_cone",
    "nearest_k_indices",
    "time_to_collision",
    "top_k_indices",
]
