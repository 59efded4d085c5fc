"""A tiny Segment Anything model with random weights, for tests that must run SAM's code path.

It is built from segment_anything's own modules exactly like `segment_anything.build_sam`
builds ViT-B/L/H, only much smaller (256 px input, 64-dim 2-block encoder, 32-dim prompt
space), so `SamPredictor` and `SamAutomaticMaskGenerator` run on it unchanged in well
under a second per image on a CPU. Its masks are meaningless: tests lower SAM's
thresholds to get records out of it.
"""

from functools import partial

import torch
from segment_anything.modeling import ImageEncoderViT, MaskDecoder, PromptEncoder, Sam, TwoWayTransformer

IMG_SIZE = 256  # px, long side SamPredictor resizes every image to (sam.image_encoder.img_size)
PATCH_SIZE = 16  # px
PROMPT_EMBED_DIM = 32
ENCODER_EMBED_DIM = 64  # "image_encoder.patch_embed.proj.weight" has this many rows (no real SAM has 64)


def build_tiny_sam(seed: int = 0) -> Sam:
    """A randomly initialised, deterministic (per `seed`) SAM in eval mode, on the CPU."""
    torch.manual_seed(seed)
    embedding_size = IMG_SIZE // PATCH_SIZE
    sam = Sam(
        image_encoder=ImageEncoderViT(
            img_size=IMG_SIZE,
            patch_size=PATCH_SIZE,
            embed_dim=ENCODER_EMBED_DIM,
            depth=2,
            num_heads=2,
            mlp_ratio=4,
            norm_layer=partial(torch.nn.LayerNorm, eps=1e-6),
            qkv_bias=True,
            use_rel_pos=True,
            global_attn_indexes=(1,),
            window_size=4,
            out_chans=PROMPT_EMBED_DIM,
        ),
        prompt_encoder=PromptEncoder(
            embed_dim=PROMPT_EMBED_DIM,
            image_embedding_size=(embedding_size, embedding_size),
            input_image_size=(IMG_SIZE, IMG_SIZE),
            mask_in_chans=16,
        ),
        mask_decoder=MaskDecoder(
            num_multimask_outputs=3,
            transformer=TwoWayTransformer(depth=2, embedding_dim=PROMPT_EMBED_DIM, mlp_dim=64, num_heads=2),
            transformer_dim=PROMPT_EMBED_DIM,
            iou_head_depth=2,
            iou_head_hidden_dim=32,
        ),
        pixel_mean=[123.675, 116.28, 103.53],
        pixel_std=[58.395, 57.12, 57.375],
    )
    return sam.eval()
