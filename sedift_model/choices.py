"""The network's named choices, written once: a leaf module (no torch), so that the configs,
the network and the CLI's ``--help`` all import the same names."""

from __future__ import annotations

from typing import Literal, get_args

__all__ = ["ARCHS", "HEADS", "Arch", "Head"]

Arch = Literal["regular", "augmented"]
"""``"regular"`` (the input image only) or ``"augmented"`` (plus the 72-hour history)."""
ARCHS: tuple[str, ...] = get_args(Arch)

Head = Literal["direct", "affine"]
"""The output head: the paper's 1x1 conv and tanh, or a smooth gain/offset on the input."""
HEADS: tuple[str, ...] = get_args(Head)
