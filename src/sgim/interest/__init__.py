"""The interest map: where the learner expects to progress, per task, region and strategy."""

from .interest_map import Choice, InterestMap
from .region import Region, progress_sample, split_score, window_progress

__all__ = ["Choice", "InterestMap", "Region", "progress_sample", "split_score", "window_progress"]
