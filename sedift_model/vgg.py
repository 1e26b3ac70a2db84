"""VGG16 transfer learning: load a torchvision-format state dict into the encoder.

The file is a local ``torch.save``\\ d state dict in torchvision's ``vgg16`` layout (for example
``torchvision.models.vgg16(weights="IMAGENET1K_V1").state_dict()`` saved once on a machine with
torchvision, or the ``vgg16-397923af.pth`` file torchvision caches). Only the 13 conv layers are
used: ``features.{0,2,5,7,10,12,14,17,19,21,24,26,28}.{weight,bias}``; classifier keys are
ignored. Nothing is downloaded and torchvision is not needed.

The first conv takes RGB; the network takes one gray channel. Feeding a gray image ``g``
replicated to three channels through weights ``W[:, c]`` equals feeding ``g`` through
``sum_c W[:, c]``, so the RGB weights are summed into one input channel.

A narrower network (``width`` < 1, e.g. 0.125 for CPU runs) gets the leading filters of every
layer: conv ``k`` keeps the first ``round(out * width)`` filters and, of each, the weights on
the first ``round(in * width)`` input channels (the filters the previous layer kept). The first
layer's filters are then exactly VGG16's; deeper layers lose the inputs from the dropped
filters, so this is a starting point, not VGG16's function.
"""

from __future__ import annotations

import os
from pathlib import Path

import torch

from sedift_data.errors import CheckpointError, InputNotFoundError
from sedift_model.network import SediftUNet

__all__ = ["VGG16_CONV_INDICES", "load_vgg16_encoder", "read_vgg16_state_dict"]

#: Indices of the 13 conv layers in torchvision's ``vgg16().features``.
VGG16_CONV_INDICES: tuple[int, ...] = (0, 2, 5, 7, 10, 12, 14, 17, 19, 21, 24, 26, 28)
_VGG16_WIDTHS = (64, 64, 128, 128, 256, 256, 256, 512, 512, 512, 512, 512, 512)


def read_vgg16_state_dict(path: str | os.PathLike[str]) -> dict[str, torch.Tensor]:
    """Read and check the 13 conv layers of a torchvision-format VGG16 state dict.

    Args:
        path: A file written by ``torch.save(vgg16.state_dict(), path)``; loaded with
            ``weights_only=True`` (no code is executed).

    Returns:
        ``{"features.N.weight": (out, in, 3, 3) float32, "features.N.bias": (out,)}`` for the
        13 conv indices, with the first conv still RGB (64, 3, 3, 3).

    Raises:
        InputNotFoundError: If the file does not exist.
        CheckpointError: If it is not a state dict, or a conv key is missing or misshaped.
    """
    path = Path(path)
    if not path.is_file():
        raise InputNotFoundError("VGG16 weights file not found", path=path)
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:  # torch.load raises many types on a corrupt file
        raise CheckpointError(f"not a torch state dict file ({err})", path=path) from err
    if isinstance(state, dict) and "state_dict" in state and isinstance(state["state_dict"], dict):
        state = state["state_dict"]
    if not isinstance(state, dict):
        raise CheckpointError(
            f"expected a VGG16 state dict (a dict of tensors), got {type(state).__name__}",
            path=path,
        )
    out: dict[str, torch.Tensor] = {}
    in_ch = 3
    for index, width in zip(VGG16_CONV_INDICES, _VGG16_WIDTHS, strict=True):
        shapes = {"weight": (width, in_ch, 3, 3), "bias": (width,)}
        for kind, shape in shapes.items():
            key = f"features.{index}.{kind}"
            value = state.get(key)
            if value is None:
                raise CheckpointError(
                    f"no {key!r}: not a torchvision-format VGG16 state dict (expected keys "
                    f"features.{{{','.join(map(str, VGG16_CONV_INDICES))}}}.{{weight,bias}})",
                    path=path,
                )
            if not isinstance(value, torch.Tensor) or tuple(value.shape) != shape:
                got = tuple(value.shape) if isinstance(value, torch.Tensor) else type(value)
                raise CheckpointError(f"{key} has shape {got}, VGG16 has {shape}", path=path)
            out[key] = value.detach().to(torch.float32)
        in_ch = width
    return out


def load_vgg16_encoder(net: SediftUNet, path: str | os.PathLike[str]) -> SediftUNet:
    """Initialise ``net``'s 13 encoder convs from a torchvision VGG16 state dict, in place.

    The first conv's RGB weights are summed into the network's single input channel; a
    network of ``width`` < 1 takes the leading filters of each layer (module docstring).

    Args:
        net: A network with one input channel, ``width`` <= 1.
        path: The local VGG16 state dict file (see :func:`read_vgg16_state_dict`).

    Returns:
        ``net`` (for chaining).

    Raises:
        ValueError: If ``net`` has more than one input channel or a width above 1.
        InputNotFoundError, CheckpointError: For a missing or wrong file.
    """
    if net.width > 1.0 or net.in_channels != 1:
        raise ValueError(
            f"VGG16 weights fit a 1-channel network of width <= 1; got width {net.width}, "
            f"{net.in_channels} input channels"
        )
    state = read_vgg16_state_dict(path)
    convs = net.encoder_convs()
    with torch.no_grad():
        for i, (index, conv) in enumerate(zip(VGG16_CONV_INDICES, convs, strict=True)):
            weight = state[f"features.{index}.weight"]
            if i == 0:
                weight = weight.sum(dim=1, keepdim=True)
            out_ch, in_ch = conv.weight.shape[:2]
            conv.weight.copy_(weight[:out_ch, :in_ch])
            if conv.bias is not None:
                conv.bias.copy_(state[f"features.{index}.bias"][:out_ch])
    return net
