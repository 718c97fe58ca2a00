"""AnyUser's standard encoders: φ_S (sketch keypoints), φ_V (vision), φ_L (text).

Registered names:

* ``sketch_conv`` (sketch, 256): the paper's 1-D convolutional keypoint detector.
* ``household_cnn`` (vision, 192): a compact convolutional encoder (CLS + 14 × 14 patch grid)
  pre-trained on HouseholdSketch-Sim renders (semantic class, free height, depth per patch)
  and frozen; works offline.
* ``vit_b16`` (vision, 768): ViT-B/16 loading ImageNet weights from a local file.
* ``minilm`` (text, 384): all-MiniLM-L6-v2, the packaged weights (offline), frozen.
* ``clip_text`` (text, 512): CLIP ViT-B/16's text transformer, weights from a local file.

Importing this module never imports torch; the factories do.
"""

from __future__ import annotations

from typing import Any

from anyuser import hookimpl
from anyuser.specs import EncoderSpec

__version__ = "0.1.0"


def _sketch(**options: Any) -> Any:
    from anyuser_encoders_standard.sketch import SketchKeypointEncoder

    return SketchKeypointEncoder(**options)


def _household(**options: Any) -> Any:
    from anyuser_encoders_standard.vision import household_cnn

    return household_cnn(**options)


def _vit(**options: Any) -> Any:
    from anyuser_encoders_standard.vit import vit_b16

    return vit_b16(**options)


def _clip_text(**options: Any) -> Any:
    from anyuser_encoders_standard.clip_text import clip_text

    return clip_text(**options)


def _minilm(**options: Any) -> Any:
    from anyuser_encoders_standard.text import MiniLM

    return MiniLM(**options)


@hookimpl
def anyuser_register_encoders(register: Any) -> None:
    register(EncoderSpec("sketch_conv", "1-D conv keypoint detector over a segment's points (φ_S)",
                         "sketch", _sketch, 256))
    register(EncoderSpec("household_cnn", "compact CNN pre-trained on HouseholdSketch-Sim renders, frozen "
                         "(φ_V, offline default)", "vision", _household, 192))
    register(EncoderSpec("vit_b16", "ViT-B/16 with ImageNet weights from a local file (φ_V)", "vision",
                         _vit, 768))
    register(EncoderSpec("minilm", "all-MiniLM-L6-v2 sentence encoder, packaged weights, frozen (φ_L)",
                         "text", _minilm, 384))
    register(EncoderSpec("clip_text", "CLIP ViT-B/16 text transformer with weights from a local file (φ_L)",
                         "text", _clip_text, 512))
