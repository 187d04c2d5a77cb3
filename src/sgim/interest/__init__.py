"""The interest map: where the learner expects to progress, per task, region and strategy."""

from .interest_map import Choice, InterestMap
from .region import Region, progress, split_score

__all__ = ["Choice", "InterestMap", "Region", "progress", "split_score"]
