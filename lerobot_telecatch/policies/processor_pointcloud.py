"""Processor step shared by the point-cloud policies (registered so saved pipelines reload)."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from lerobot.configs import PipelineFeatureType, PolicyFeature
from lerobot.processor import ObservationProcessorStep, ProcessorStepRegistry

from ..core.keys import OBS_POINT_CLOUD
from .pointcloud_diffusion import check_point_cloud, point_cloud_error

POINT_CLOUD_STEP_NAME = "telecatch_point_cloud_processor"


@ProcessorStepRegistry.register(name=POINT_CLOUD_STEP_NAME)
@dataclass
class PointCloudProcessorStep(ObservationProcessorStep):
    """Checks ``observation.point_cloud`` (present, (..., num_points, 3), finite) with an error that
    names the feature and the expected shape, and adds the batch dimension to an unbatched (N, 3)
    cloud (LeRobot's AddBatchDimensionProcessorStep only batches 1-D states and 3-D images).
    Place it after the batch step and before normalisation."""

    key: str = OBS_POINT_CLOUD
    num_points: int = 1300
    required: bool = True

    def observation(self, observation: dict[str, Any]) -> dict[str, Any]:
        if self.key not in observation:
            if self.required:
                raise point_cloud_error(self.key, self.num_points,
                                        f"missing from the observation (keys: {sorted(observation)})")
            return observation
        cloud = observation[self.key]
        check_point_cloud(cloud, self.key, self.num_points)
        if cloud.dim() == 2:
            observation[self.key] = cloud.unsqueeze(0)  # (N, 3) -> (1, N, 3)
        return observation

    def get_config(self) -> dict[str, Any]:
        return {"key": self.key, "num_points": self.num_points, "required": self.required}

    def transform_features(
        self, features: dict[PipelineFeatureType, dict[str, PolicyFeature]]
    ) -> dict[PipelineFeatureType, dict[str, PolicyFeature]]:
        return features


def make_point_cloud_pre_post_processors(config, dataset_stats=None):
    """Rename -> Batch -> PointCloud check/batch -> Device -> Normalise; Unnormalise -> CPU."""
    from lerobot.processor.factory import make_default_policy_processor_steps, make_policy_processor_pipelines

    s = make_default_policy_processor_steps(config, dataset_stats)
    check = PointCloudProcessorStep(key=config.point_cloud_key, num_points=config.num_points)
    return make_policy_processor_pipelines(
        input_steps=[s.rename_observations, s.add_batch_dim, check, s.to_device, s.normalize],
        output_steps=[s.unnormalize, s.to_cpu],
    )
