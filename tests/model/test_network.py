"""The Se-DIFT U-Net: exact parameter counts, layer widths, shapes, padding, global vector."""

from __future__ import annotations

import itertools

import pytest
import torch
import torch.nn.functional as F
from torch import nn

from sedift_model.network import GLOBAL_DIM, SediftUNet, build_network

# The paper's text (VGG16 encoder; t-conv + conv3 decoder 512x3, 512x3, 256x3, 128x2, 64x2;
# 1x1 head; fusion 584 -> 512) gives these; the paper's table reports 41,857,666 / 42,336,898.
_DEFAULT_THREADS = torch.get_num_threads()
REGULAR_PARAMS = 42_772_801
AUGMENTED_PARAMS = 43_072_321


def _count(net: nn.Module) -> int:
    return sum(p.numel() for p in net.parameters())


@pytest.mark.parametrize(
    ("arch", "expected"), [("regular", REGULAR_PARAMS), ("augmented", AUGMENTED_PARAMS)]
)
def test_parameter_counts_are_exact(arch: str, expected: int) -> None:
    with torch.device("meta"):  # no memory, no init cost
        net = build_network(arch)  # type: ignore[arg-type]
    assert _count(net) == expected


def test_counts_by_hand_match_the_layer_sequence() -> None:
    def conv(c_in: int, c_out: int, k: int = 3) -> int:
        return c_in * c_out * k * k + c_out

    widths = [1, 64, 64, 128, 128, 256, 256, 256, 512, 512, 512, 512, 512, 512]
    encoder = sum(conv(a, b) for a, b in itertools.pairwise(widths))
    decoder, prev = 0, 512
    for width, n in [(512, 3), (512, 3), (256, 3), (128, 2), (64, 2)]:
        decoder += conv(prev, width)  # 3x3 transposed conv to the stage width
        decoder += conv(2 * width, width) + (n - 1) * conv(width, width)  # concat with skip
        prev = width
    head = conv(64, 1, 1)
    assert encoder + decoder + head == REGULAR_PARAMS
    assert REGULAR_PARAMS + conv(584, 512, 1) == AUGMENTED_PARAMS
    # the paper's totals are 2 mod 64; ours end in a 64 -> 1 conv with bias (65 = 1 mod 64)
    assert 41_857_666 % 64 == 2 and 42_336_898 % 64 == 2
    assert round(100 * (REGULAR_PARAMS / 41_857_666 - 1), 1) == 2.2
    assert round(100 * (AUGMENTED_PARAMS / 42_336_898 - 1), 1) == 1.7


def test_layer_widths() -> None:
    with torch.device("meta"):
        net = build_network("augmented")
    convs = net.encoder_convs()
    assert [c.out_channels for c in convs] == [64, 64, 128, 128, 256, 256, 256] + [512] * 6
    assert convs[0].in_channels == 1
    assert tuple(net.fusion[0].weight.shape) == (512, 584, 1, 1)  # type: ignore[index]
    ups = [stage.up for stage in net.decoder]
    assert [tuple(u.weight.shape) for u in ups] == [
        (512, 512, 3, 3),
        (512, 512, 3, 3),
        (512, 256, 3, 3),
        (256, 128, 3, 3),
        (128, 64, 3, 3),
    ]
    assert all(u.stride == (2, 2) and u.output_padding == (1, 1) for u in ups)
    first_convs = [stage.block.convs()[0] for stage in net.decoder]
    assert [c.in_channels for c in first_convs] == [1024, 1024, 512, 256, 128]
    assert [len(stage.block.convs()) for stage in net.decoder] == [3, 3, 3, 2, 2]
    assert tuple(net.head.weight.shape) == (1, 64, 1, 1)
    assert not any(isinstance(m, nn.BatchNorm2d) for m in net.modules())
    # dropout on the skips much higher than elsewhere
    assert net.decoder[0].skip_dropout.p == 0.5 and net.decoder[0].dropout.p == 0.1


@pytest.mark.slow  # ~30 s on 2 CPU cores; the same claims hold at width 1/16 (test below)
def test_forward_full_size_batch_one() -> None:
    torch.set_num_threads(_DEFAULT_THREADS)  # one large forward: all cores help here
    torch.manual_seed(0)
    net = build_network("regular").eval()
    with torch.no_grad():
        out = net(torch.randn(1, 1, 480, 640))
    assert out.shape == (1, 1, 480, 640)
    assert torch.isfinite(out).all()
    assert out.min() >= -1 and out.max() <= 1
    assert out.std() > 0  # not a constant image


@pytest.mark.parametrize("size", [(1, 1), (17, 23), (33, 65), (64, 80)])
def test_any_size_is_padded_and_cropped_back(size: tuple[int, int]) -> None:
    torch.manual_seed(0)
    net = build_network("augmented", width=1 / 16).eval()
    x = torch.randn(2, 1, *size)
    w = torch.randn(2, GLOBAL_DIM)
    with torch.no_grad():
        out = net(x, w)
    assert out.shape == (2, 1, *size)
    assert torch.isfinite(out).all()


def test_crop_returns_the_region_of_the_input() -> None:
    # padding by hand (replicate, split evenly) to 64x64 and cropping gives the same output
    torch.manual_seed(1)
    net = build_network("regular", width=1 / 16).eval()
    x = torch.randn(1, 1, 40, 50)
    padded = F.pad(x, (7, 7, 12, 12), mode="replicate")
    with torch.no_grad():
        direct = net(x)
        by_hand = net(padded)[..., 12:52, 7:57]
    torch.testing.assert_close(direct, by_hand)


def test_augmented_output_depends_on_the_global_vector() -> None:
    torch.manual_seed(0)
    net = build_network("augmented", width=1 / 8).eval()
    x = torch.randn(1, 1, 32, 48)
    with torch.no_grad():
        a = net(x, torch.zeros(1, GLOBAL_DIM))
        b = net(x, torch.full((1, GLOBAL_DIM), 2.0))
        c = net(x, torch.zeros(1, GLOBAL_DIM))
    assert (a - b).abs().max() > 1e-4
    torch.testing.assert_close(a, c)


def test_regular_ignores_the_vector_and_augmented_requires_it() -> None:
    torch.manual_seed(0)
    regular = build_network("regular", width=1 / 16).eval()
    x = torch.randn(1, 1, 32, 32)
    with torch.no_grad():
        torch.testing.assert_close(regular(x, None), regular(x, torch.randn(1, GLOBAL_DIM)))
    augmented = build_network("augmented", width=1 / 16)
    with pytest.raises(ValueError, match="global vector"):
        augmented(x)
    with pytest.raises(ValueError, match="weather must be"):
        augmented(x, torch.randn(1, 5))


def test_bad_inputs_raise_value_error() -> None:
    net = build_network("regular", width=1 / 16)
    with pytest.raises(ValueError, match=r"\(B, 1, H, W\)"):
        net(torch.randn(1, 3, 32, 32))
    with pytest.raises(ValueError, match=r"\(B, 1, H, W\)"):
        net(torch.randn(32, 32))
    with pytest.raises(ValueError, match="arch"):
        build_network("big")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="width"):
        SediftUNet(width=0)
    with pytest.raises(ValueError, match="skip_dropout"):
        SediftUNet(skip_dropout=1.0)


def test_width_multiplier_scales_channels() -> None:
    net = build_network("augmented", width=0.125)
    convs = net.encoder_convs()
    assert [c.out_channels for c in convs] == [8, 8, 16, 16, 32, 32, 32] + [64] * 6
    assert net.fusion[0].in_channels == 64 + GLOBAL_DIM  # type: ignore[index]
    assert _count(net) < REGULAR_PARAMS / 50


def test_one_optimiser_step_reduces_the_loss(device: str) -> None:
    torch.manual_seed(0)
    net = build_network("augmented", width=1 / 8).to(device)
    x = torch.randn(2, 1, 32, 32, device=device)
    w = torch.randn(2, GLOBAL_DIM, device=device)
    target = torch.tanh(0.5 * x)  # a learnable pixel-wise relation
    opt = torch.optim.Adam(net.parameters(), lr=1e-3)

    def loss() -> torch.Tensor:
        return (net(x, w) - target).abs().mean()

    net.eval()
    with torch.no_grad():
        before = loss().item()
    net.train()
    opt.zero_grad()
    loss().backward()
    opt.step()
    net.eval()
    with torch.no_grad():
        after = loss().item()
    assert after < before


def test_affine_head_applies_a_smooth_gain_and_offset_to_the_input() -> None:
    # known answer: a head with zero weights and biases (gain g, offset b) gives tanh(g x + b)
    net = build_network(width=0.0625, head="affine").eval()
    assert net.head.out_channels == 2
    with torch.no_grad():
        net.head.weight.zero_()
        net.head.bias.copy_(torch.tensor([-0.5, 0.25]))
    x = torch.randn(1, 1, 40, 50)  # padded to 64x64 inside: the gain applies to the input
    y = net(x)
    torch.testing.assert_close(y, torch.tanh(-0.5 * x + 0.25), atol=1e-6, rtol=0)
    # one extra output channel of the 1x1 head: in_channels + 1 parameters more than direct
    direct = build_network(width=0.0625)
    extra = sum(p.numel() for p in net.parameters()) - sum(p.numel() for p in direct.parameters())
    assert extra == net.head.in_channels + 1


def test_affine_head_edges_are_the_inputs_edges() -> None:
    # a step edge in the input stays a step in the output, whatever the (smooth) coefficients
    torch.manual_seed(0)
    net = build_network(width=0.0625, head="affine").eval()
    x = torch.zeros(1, 1, 32, 32)
    x[..., 16:] = 2.0
    with torch.no_grad():
        net.head.bias.copy_(torch.tensor([0.4, 0.0]))  # random weights, a gain around 0.4
        y = net(x)[0, 0]
    step = (y[:, 16] - y[:, 15]).abs()
    inside = (y[:, 20] - y[:, 19]).abs()
    assert float(step.min()) > 5 * float(inside.max())


def test_unknown_head_is_refused() -> None:
    with pytest.raises(ValueError, match="head must be 'direct' or 'affine'"):
        build_network(head="residual")  # type: ignore[arg-type]
