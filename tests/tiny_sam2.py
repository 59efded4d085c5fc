"""A tiny SAM 2 with random weights, for tests that must run SAM 2's code path.

It is the sam2 package's smallest model config (`configs/sam2.1/sam2.1_hiera_t.yaml`) built by
`sam2.build_sam.build_sam2` with Hydra overrides that shrink it (TINY_SAM2_OVERRIDES: a 5-block
Hiera of width 8, 32-dim prompt space, one-layer memory modules): 0.66 M parameters against
Hiera-tiny's 39 M. The input stays 1024 px (SAM 2's image predictor assumes it), so
`SAM2AutomaticMaskGenerator` runs on it unchanged, about a second per image on a CPU at a
few points per side. Its masks are meaningless: tests lower the thresholds to get records.
"""

from pathlib import Path

import torch
from sam2.modeling.sam2_base import SAM2Base

from binpick.proposals.sam2 import build_random_sam2

TINY_SAM2_CONFIG = "configs/sam2.1/sam2.1_hiera_t.yaml"
TINY_SAM2_OVERRIDES = [
    "model.image_encoder.trunk.embed_dim=8",
    "model.image_encoder.trunk.stages=[1,1,2,1]",
    "model.image_encoder.trunk.global_att_blocks=[3]",
    "model.image_encoder.neck.backbone_channel_list=[64,32,16,8]",
    "model.image_encoder.neck.d_model=32",
    "model.image_encoder.neck.position_encoding.num_pos_feats=32",
    "model.memory_attention.d_model=32",
    "model.memory_attention.num_layers=1",
    "model.memory_attention.layer.d_model=32",
    "model.memory_attention.layer.dim_feedforward=64",
    "model.memory_attention.layer.self_attention.embedding_dim=32",
    "model.memory_attention.layer.cross_attention.embedding_dim=32",
    "++model.memory_encoder.in_dim=32",
    "++model.memory_encoder.mask_downsampler.embed_dim=32",
    "model.memory_encoder.fuser.layer.dim=32",
    "model.memory_encoder.fuser.num_layers=1",
]


def build_tiny_sam2(seed: int = 0) -> SAM2Base:
    """A randomly initialised, deterministic (per `seed`) tiny SAM 2 in eval mode, on the CPU."""
    torch.manual_seed(seed)
    return build_random_sam2(TINY_SAM2_CONFIG, TINY_SAM2_OVERRIDES)


def write_official_checkpoint(model: torch.nn.Module, path: Path) -> Path:
    """`path`, holding `model`'s weights in the official SAM 2 format: {"model": state dict}."""
    torch.save({"model": model.state_dict()}, path)
    return path
