"""Pre/post-processors of `dp3`: LeRobot's default pipeline plus the point-cloud check/batch step, the
pipeline both point-cloud policies share. LeRobot finds it by name (``make_dp3_pre_post_processors`` in
``processor_dp3``, called as ``(config, dataset_stats=...)``)."""
from ..processor_pointcloud import make_point_cloud_pre_post_processors as make_dp3_pre_post_processors

__all__ = ["make_dp3_pre_post_processors"]
