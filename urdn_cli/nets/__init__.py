"""Networks: ResNet encoder, PixelShuffle/ICNR depth decoder, pose network, sigmoid-to-metres output,
and ``load_predictor`` for trained checkpoints."""

from .checkpoint import Checkpoint, load_checkpoint
from .depth_net import DepthNet
from .encoder import ResnetEncoder, load_pretrained
from .output import default_output, depth_to_distance, distance_to_depth, sigmoid_to_metres
from .pose import PoseNet, invert_pose, pose_matrix, rotation_from_axisangle
from .predictor import Predictor, load_predictor, read_checkpoint

__all__ = [
    "Checkpoint",
    "DepthNet",
    "PoseNet",
    "Predictor",
    "ResnetEncoder",
    "default_output",
    "depth_to_distance",
    "distance_to_depth",
    "invert_pose",
    "load_checkpoint",
    "load_predictor",
    "load_pretrained",
    "pose_matrix",
    "read_checkpoint",
    "rotation_from_axisangle",
    "sigmoid_to_metres",
]
