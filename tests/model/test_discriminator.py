"""The pix2pix 70x70 PatchGAN discriminator."""

from __future__ import annotations

import pytest
import torch
from torch import nn

from sedift_model.discriminator import PatchDiscriminator, build_discriminator


def test_parameter_count_is_pix2pix() -> None:
    disc = build_discriminator()
    # C64 (bias) / C128, C256, C512 (no bias, batch norm) / 512 -> 1 (bias), 4x4 kernels
    by_hand = (2 * 64 * 16 + 64) + (64 * 128 * 16 + 2 * 128) + (128 * 256 * 16 + 2 * 256)
    by_hand += (256 * 512 * 16 + 2 * 512) + (512 * 16 + 1)
    assert by_hand == 2_764_609
    assert sum(p.numel() for p in disc.parameters()) == 2_764_609


def test_batch_norm_after_every_conv_but_the_first() -> None:
    layers = list(build_discriminator().model)
    assert isinstance(layers[0], nn.Conv2d) and not isinstance(layers[1], nn.BatchNorm2d)
    assert sum(isinstance(m, nn.BatchNorm2d) for m in layers) == 3


def test_output_is_30x30_patches_for_256x256() -> None:
    disc = build_discriminator()
    out = disc(torch.randn(2, 2, 256, 256))
    assert out.shape == (2, 1, 30, 30)


def test_receptive_field_is_70x70() -> None:
    torch.manual_seed(0)
    disc = build_discriminator().eval()  # eval: batch statistics would couple all pixels
    x = torch.randn(1, 2, 160, 160, requires_grad=True)
    out = disc(x)
    out[0, 0, out.shape[2] // 2, out.shape[3] // 2].backward()
    assert x.grad is not None
    rows, cols = torch.nonzero(x.grad.abs().sum(1)[0], as_tuple=True)
    assert rows.max() - rows.min() + 1 == 70
    assert cols.max() - cols.min() + 1 == 70


def test_wrong_channels_raise() -> None:
    disc = PatchDiscriminator(in_channels=2)
    with pytest.raises(ValueError, match=r"\(B, 2, H, W\)"):
        disc(torch.randn(1, 3, 64, 64))
