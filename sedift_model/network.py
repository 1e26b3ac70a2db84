"""The Se-DIFT encoder-decoder (paper table "layeroverview"), regular and augmented.

Encoder: VGG16's 13 conv layers (3x3, stride 1, same padding) with leaky ReLU and 2x2 max
pooling after each of the five blocks, on a 1-channel mean-normalised image; at 480x640 the
coding is 15x20x512. Augmented: the 72-value global vector (the hourly air temperature of the
last 72 hours) is tiled over the coding, concatenated (584 channels) and fused by the paper's
eq. (1), a 1x1 conv 584->512 followed by the same activation. Decoder: five stages, each a 3x3
stride-2 transposed conv (exact 2x upsampling) to the stage width, concatenated with the
encoder block output of the same resolution (conv5_3, conv4_3, conv3_3, conv2_2, conv1_2),
then conv3 blocks of widths 512x3, 512x3, 256x3, 128x2, 64x2; a 1x1 output conv and tanh.
No batch norm (so that pretrained VGG16 weights apply).

Parameter counts at ``width=1``: 42,772,801 regular, 43,072,321 augmented (the fusion conv adds
584*512 + 512 = 299,520). The paper reports 41,857,666 and 42,336,898; its totals are 2 mod 64,
which no head ending in a 64->1 conv (bias included) can give, so its implementation differs
from its text; we follow the text.

Dropout (the paper names no rates): ``skip_dropout=0.5`` on every skip tensor, ``dropout=0.1``
on the (fused) coding and after each decoder stage. Leaky ReLU slope 0.2.

Any input size works: the input is padded (edge replication, split evenly) to a multiple of 32
and the output cropped back.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence

import torch
import torch.nn.functional as F
from torch import nn

from sedift_model.choices import ARCHS, HEADS, Arch, Head

__all__ = [
    "DECODER_WIDTHS",
    "ENCODER_WIDTHS",
    "GLOBAL_DIM",
    "SediftUNet",
    "build_network",
]

logger = logging.getLogger(__name__)

#: VGG16 conv widths per encoder block (conv1_x .. conv5_x).
ENCODER_WIDTHS: tuple[tuple[int, ...], ...] = (
    (64, 64),
    (128, 128),
    (256, 256, 256),
    (512, 512, 512),
    (512, 512, 512),
)
#: Decoder conv widths per stage, from the coding up (table layeroverview).
DECODER_WIDTHS: tuple[tuple[int, ...], ...] = (
    (512, 512, 512),
    (512, 512, 512),
    (256, 256, 256),
    (128, 128),
    (64, 64),
)
#: Length of the global feature vector of the augmented network (72 hourly temperatures).
GLOBAL_DIM = 72
#: The input is padded to a multiple of this (five 2x2 poolings).
SIZE_MULTIPLE = 32

#: The affine head's coefficient maps are averaged over cells of this many pixels (a side),
#: then interpolated back: the prediction's edges are the input's, its polarity and offset
#: change only over a few pixels.
AFFINE_CELL_PX = 4


def _scaled(channels: int, width: float) -> int:
    return max(1, round(channels * width))


class _ConvBlock(nn.Module):
    """A run of 3x3 same-padding convs, each followed by leaky ReLU."""

    def __init__(self, in_ch: int, widths: Sequence[int], *, slope: float) -> None:
        super().__init__()
        layers: list[nn.Module] = []
        for out_ch in widths:
            layers += [nn.Conv2d(in_ch, out_ch, 3, padding=1), nn.LeakyReLU(slope)]
            in_ch = out_ch
        self.layers = nn.Sequential(*layers)
        self.out_channels = in_ch

    def convs(self) -> list[nn.Conv2d]:
        return [m for m in self.layers if isinstance(m, nn.Conv2d)]

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.layers(x)


class _DecoderStage(nn.Module):
    """Transposed-conv 2x upsampling, concat with the (dropped-out) skip, conv block."""

    def __init__(
        self,
        in_ch: int,
        skip_ch: int,
        widths: Sequence[int],
        *,
        slope: float,
        dropout: float,
        skip_dropout: float,
    ) -> None:
        super().__init__()
        # kernel 3, stride 2, padding 1, output_padding 1: exactly 2x (H -> 2H)
        self.up = nn.ConvTranspose2d(in_ch, widths[0], 3, stride=2, padding=1, output_padding=1)
        self.act = nn.LeakyReLU(slope)
        self.skip_dropout = nn.Dropout(skip_dropout)
        self.block = _ConvBlock(widths[0] + skip_ch, widths, slope=slope)
        self.dropout = nn.Dropout(dropout)
        self.out_channels = self.block.out_channels

    def forward(self, x: torch.Tensor, skip: torch.Tensor) -> torch.Tensor:
        x = self.act(self.up(x))
        x = torch.cat([x, self.skip_dropout(skip)], dim=1)
        return self.dropout(self.block(x))


class SediftUNet(nn.Module):
    """The Se-DIFT U-Net: VGG16 encoder, optional global-vector fusion, symmetric decoder.

    Args:
        in_channels: Input channels (1: the mean-normalised grayscale image).
        out_channels: Output channels (1: the predicted image, in [-1, 1]).
        global_dim: Length of the global feature vector; 0 is the regular network, 72 the
            augmented one.
        width: Channel multiplier; 1.0 is the paper's network, 0.125 a CPU-friendly variant.
            The global vector is never scaled.
        dropout: Dropout rate on the coding and after each decoder stage.
        skip_dropout: Dropout rate on the skip connections (the paper: "much higher").
        negative_slope: Slope of the leaky ReLUs.
        head: ``"direct"`` or ``"affine"`` (see :func:`build_network`).

    Raises:
        ValueError: For a non-positive width or channel count, or a rate outside [0, 1).
    """

    def __init__(
        self,
        *,
        in_channels: int = 1,
        out_channels: int = 1,
        global_dim: int = 0,
        width: float = 1.0,
        dropout: float = 0.1,
        skip_dropout: float = 0.5,
        negative_slope: float = 0.2,
        head: Head = "direct",
    ) -> None:
        super().__init__()
        if head not in HEADS:
            raise ValueError(f"head must be 'direct' or 'affine', got {head!r}")
        if head == "affine" and in_channels != out_channels:
            raise ValueError("the affine head needs as many input as output channels")
        if in_channels < 1 or out_channels < 1:
            raise ValueError(f"channel counts must be >= 1, got {in_channels}, {out_channels}")
        if global_dim < 0:
            raise ValueError(f"global_dim must be >= 0, got {global_dim}")
        if not width > 0:
            raise ValueError(f"width must be > 0, got {width}")
        for name, rate in (("dropout", dropout), ("skip_dropout", skip_dropout)):
            if not 0.0 <= rate < 1.0:
                raise ValueError(f"{name} must be in [0, 1), got {rate}")
        self.in_channels = in_channels
        self.out_channels = out_channels
        self.global_dim = global_dim
        self.width = float(width)
        self.dropout_rate = float(dropout)
        self.skip_dropout_rate = float(skip_dropout)
        self.negative_slope = float(negative_slope)
        self.head_kind: Head = head

        enc_widths = [[_scaled(c, width) for c in block] for block in ENCODER_WIDTHS]
        dec_widths = [[_scaled(c, width) for c in stage] for stage in DECODER_WIDTHS]

        self.encoder = nn.ModuleList()
        ch = in_channels
        skip_channels = []
        for widths in enc_widths:
            block = _ConvBlock(ch, widths, slope=negative_slope)
            self.encoder.append(block)
            ch = block.out_channels
            skip_channels.append(ch)
        self.pool = nn.MaxPool2d(2)
        self.coding_channels = ch

        self.fusion: nn.Sequential | None = None
        if global_dim > 0:
            # eq. (1): y_uv = sigma(W [a_uv; y_global] + b), a 1x1 conv over the tiled vector
            self.fusion = nn.Sequential(
                nn.Conv2d(ch + global_dim, ch, 1), nn.LeakyReLU(negative_slope)
            )
        self.coding_dropout = nn.Dropout(dropout)

        self.decoder = nn.ModuleList()
        for widths, skip_ch in zip(dec_widths, reversed(skip_channels), strict=True):
            stage = _DecoderStage(
                ch,
                skip_ch,
                widths,
                slope=negative_slope,
                dropout=dropout,
                skip_dropout=skip_dropout,
            )
            self.decoder.append(stage)
            ch = stage.out_channels
        self.head = nn.Conv2d(ch, out_channels * (2 if head == "affine" else 1), 1)
        self._init_weights()

    def _init_weights(self) -> None:
        # He initialisation for leaky ReLU keeps activations from shrinking through the 26
        # convs of the path (PyTorch's default, a=sqrt(5), would), zero biases; the output
        # conv is Xavier scaled by 0.1, so the untrained tanh starts unsaturated (std ~0.05).
        for module in self.modules():
            if isinstance(module, nn.Conv2d | nn.ConvTranspose2d):
                nn.init.kaiming_normal_(
                    module.weight, a=self.negative_slope, nonlinearity="leaky_relu"
                )
                if module.bias is not None:
                    nn.init.zeros_(module.bias)
        nn.init.xavier_uniform_(self.head.weight, gain=0.1)

    @property
    def arch(self) -> Arch:
        """``"augmented"`` when the network takes a global vector, else ``"regular"``."""
        return "augmented" if self.global_dim > 0 else "regular"

    def encoder_convs(self) -> list[nn.Conv2d]:
        """The 13 encoder convs in VGG16 order (conv1_1 .. conv5_3)."""
        return [conv for block in self.encoder if isinstance(block, _ConvBlock)
                for conv in block.convs()]

    def forward(self, x: torch.Tensor, weather: torch.Tensor | None = None) -> torch.Tensor:
        """Predict the other modality.

        Args:
            x: (B, in_channels, H, W) float, the mean-normalised input; any H, W >= 1.
            weather: (B, global_dim) float, the normalised global vector; required by the
                augmented network, ignored by the regular one (may be None).

        Returns:
            (B, out_channels, H, W) in [-1, 1] (tanh).

        Raises:
            ValueError: If the shapes do not match, or the augmented network gets no vector.
        """
        if x.ndim != 4 or x.shape[1] != self.in_channels:
            raise ValueError(f"x must be (B, {self.in_channels}, H, W), got {tuple(x.shape)}")
        height, width = x.shape[-2:]
        pad_h = -height % SIZE_MULTIPLE
        pad_w = -width % SIZE_MULTIPLE
        if pad_h or pad_w:
            top, left = pad_h // 2, pad_w // 2
            x = F.pad(x, (left, pad_w - left, top, pad_h - top), mode="replicate")
        network_input = x
        skips = []
        for block in self.encoder:
            x = block(x)
            skips.append(x)
            x = self.pool(x)

        if self.fusion is not None:
            if weather is None:
                raise ValueError("the augmented network needs the global vector (weather)")
            if weather.shape != (x.shape[0], self.global_dim):
                raise ValueError(
                    f"weather must be ({x.shape[0]}, {self.global_dim}), got {tuple(weather.shape)}"
                )
            tiled = weather.to(x.dtype)[:, :, None, None].expand(-1, -1, *x.shape[-2:])
            x = self.fusion(torch.cat([x, tiled], dim=1))
        x = self.coding_dropout(x)

        for stage, skip in zip(self.decoder, reversed(skips), strict=True):
            x = stage(x, skip)
        out = self.head(x)
        if self.head_kind == "affine":
            out = self._affine(out, network_input)
        out = torch.tanh(out)
        if pad_h or pad_w:
            out = out[..., top : top + height, left : left + width]
        return out


    def _affine(self, coefficients: torch.Tensor, image: torch.Tensor) -> torch.Tensor:
        """``a * image + b`` with ``a``, ``b`` (the head's two halves) smoothed over cells of
        :data:`AFFINE_CELL_PX` pixels: (B, 2C, H, W), (B, C, H, W) -> (B, C, H, W)."""
        cell = AFFINE_CELL_PX
        size = coefficients.shape[-2:]
        smooth = F.interpolate(F.avg_pool2d(coefficients, cell, ceil_mode=True), size=size,
                               mode="bilinear", align_corners=False)
        gain, offset = smooth.chunk(2, dim=1)
        return gain * image + offset


def build_network(
    arch: Arch = "regular",
    *,
    width: float = 1.0,
    dropout: float = 0.1,
    skip_dropout: float = 0.5,
    negative_slope: float = 0.2,
    head: Head = "direct",
) -> SediftUNet:
    """Build the Se-DIFT network.

    Weights start from He-normal initialisation for leaky ReLU (fan-in, zero biases; the 1x1
    output conv Xavier-uniform with gain 0.1); load pretrained VGG16 weights into the encoder with
    :func:`sedift_model.vgg.load_vgg16_encoder`.

    Args:
        arch: ``"regular"`` (input image only) or ``"augmented"`` (plus the 72-hour
            temperature history fused into the coding).
        width: Channel multiplier (1.0 = the paper's 42.8 M / 43.1 M parameter network).
        dropout: Dropout on the coding and after each decoder stage.
        skip_dropout: Dropout on the skip connections.
        negative_slope: Leaky ReLU slope.
        head: ``"direct"`` (the paper's: a 1x1 conv and tanh) or ``"affine"`` (the 1x1 conv
            gives a gain and an offset map, smoothed over :data:`AFFINE_CELL_PX` cells; the
            output is ``tanh(gain * input + offset)``, so its edges are the input's edges).

    Returns:
        The network in training mode; call it as ``net(x, weather)``.

    Raises:
        ValueError: For an unknown ``arch`` or invalid widths/rates.
    """
    if arch not in ARCHS:
        raise ValueError(f"arch must be 'regular' or 'augmented', got {arch!r}")
    return SediftUNet(
        global_dim=GLOBAL_DIM if arch == "augmented" else 0,
        width=width,
        dropout=dropout,
        skip_dropout=skip_dropout,
        negative_slope=negative_slope,
        head=head,
    )
