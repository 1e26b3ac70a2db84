"""Training throughput and data-loader throughput: does loading keep up with the model?

Run by hand (never from the test suite)::

    .venv/bin/python benchmarks/bench_train.py                # CPU, all sections
    .venv/bin/python benchmarks/bench_train.py --quick        # skip 480x640 at width 1.0
    .venv/bin/python benchmarks/bench_train.py --device cuda  # adds --amp rows on a GPU

1. Training steps (forward + masked-L1 backward + Adam step, L1 and L1+cGAN) on fixed random
   batches, so that only the model is timed: images per second = batch / median step time
   after warm-up steps.
2. The data loader: a dataset of 480x640 samples in the real shard format
   (``sedift_data.testing.write_tiny_dataset``, the shard writer's compression) read through
   ``SediftDataset`` with training augmentation, at full size and down-scaled to 96x128,
   with 0, 1 and 2 DataLoader workers (no cache): samples per second over one epoch after a
   warm-up epoch (persistent workers, as in training).

Compare the two: where loading delivers fewer samples per second than a training step
consumes, add workers (or down-scale, or cache). Prints Markdown tables and the device.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import tempfile
import time
from pathlib import Path

import torch


def _cpu_name() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _device_label(device: str) -> str:
    if device.startswith("cuda"):
        return torch.cuda.get_device_name(torch.device(device))
    return f"{_cpu_name()}, {os.cpu_count()} logical cores"


def bench_steps(
    *,
    device: str,
    width: float,
    size: tuple[int, int],
    batch: int,
    loss: str,
    amp: bool,
    steps: int,
    warmup: int,
) -> float:
    """Median seconds per training step."""
    from sedift_model.discriminator import build_discriminator
    from sedift_model.losses import gan_loss, masked_l1
    from sedift_model.network import build_network

    torch.manual_seed(0)
    net = build_network("augmented", width=width).to(device)
    opt = torch.optim.Adam(net.parameters(), lr=1e-4)
    disc = build_discriminator().to(device) if loss == "l1+cgan" else None
    disc_opt = torch.optim.Adam(disc.parameters(), lr=1e-4) if disc is not None else None
    scaler = torch.amp.GradScaler("cuda", enabled=amp)
    x = torch.randn(batch, 1, *size, device=device)
    y = torch.rand(batch, 1, *size, device=device) * 2 - 1
    m = torch.ones_like(y)
    w = torch.randn(batch, 72, device=device)
    times = []
    for step in range(warmup + steps):
        if device.startswith("cuda"):
            torch.cuda.synchronize()
        started = time.perf_counter()
        with torch.autocast("cuda", dtype=torch.float16, enabled=amp):
            pred = net(x, w)
        if disc is not None and disc_opt is not None:
            disc_opt.zero_grad()
            with torch.autocast("cuda", dtype=torch.float16, enabled=amp):
                d_loss = 0.5 * (
                    gan_loss(disc(torch.cat([x, pred.detach()], 1)), real=False)
                    + gan_loss(disc(torch.cat([x, y], 1)), real=True)
                )
            scaler.scale(d_loss).backward()
            scaler.step(disc_opt)
        opt.zero_grad()
        with torch.autocast("cuda", dtype=torch.float16, enabled=amp):
            loss_value = 100 * masked_l1(pred.float(), y, m)
            if disc is not None:
                for p in disc.parameters():
                    p.requires_grad_(False)
                loss_value = loss_value + gan_loss(disc(torch.cat([x, pred], 1)), real=True)
                for p in disc.parameters():
                    p.requires_grad_(True)
        scaler.scale(loss_value).backward()
        scaler.step(opt)
        scaler.update()
        if device.startswith("cuda"):
            torch.cuda.synchronize()
        if step >= warmup:
            times.append(time.perf_counter() - started)
    return statistics.median(times)


def bench_loader(data: Path, *, size: tuple[int, int] | None, workers: int, batch: int) -> float:
    """Samples per second of one epoch after a warm-up epoch."""
    import sedift_data
    from sedift_model.data import EpochSampler, SediftDataset, compute_normalisation

    view = sedift_data.open_dataset(data).select(split="train")
    norm = compute_normalisation(view, direction="rgb2thermal", target_range=(-20.0, 60.0))
    ds = SediftDataset(view, norm, size=size, augment=True, cache=False)
    sampler = EpochSampler(len(ds), seed=0)
    loader = torch.utils.data.DataLoader(
        ds,
        batch_size=batch,
        sampler=sampler,
        num_workers=workers,
        persistent_workers=workers > 0,
    )
    rates = []
    for epoch in range(2):
        sampler.set_epoch(epoch)
        started = time.perf_counter()
        n = sum(b["input"].shape[0] for b in loader)
        if epoch:
            rates.append(n / (time.perf_counter() - started))
    return rates[-1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--device", default="auto", help="auto, cpu, cuda")
    parser.add_argument("--threads", type=int, default=0, help="torch threads (0 = default)")
    parser.add_argument("--quick", action="store_true", help="skip width 1.0 at 480x640")
    parser.add_argument("--steps", type=int, default=5, help="timed steps per row")
    parser.add_argument("--samples", type=int, default=48, help="480x640 samples to load")
    args = parser.parse_args()
    device = args.device
    if device == "auto":
        device = "cuda" if torch.cuda.is_available() else "cpu"
    if args.threads:
        torch.set_num_threads(args.threads)
    cuda = device.startswith("cuda")
    print(
        f"device: {device} ({_device_label(device)}); torch {torch.__version__}, "
        f"{torch.get_num_threads()} threads; load average {os.getloadavg()[0]:.1f}\n"
    )

    rows = [
        (0.125, (96, 128), 4, "l1"),
        (0.125, (96, 128), 4, "l1+cgan"),
        (1.0, (96, 128), 4, "l1"),
        (1.0, (240, 320), 1, "l1"),
    ]
    if not args.quick:
        rows.append((1.0, (480, 640), 1, "l1"))
        rows.append((1.0, (480, 640), 1, "l1+cgan"))
    print("| width | input | batch | loss | amp | s/step | images/s |")
    print("|---|---|---|---|---|---|---|")
    for width, size, batch, loss in rows:
        for amp in [False, True] if cuda else [False]:
            big = size[0] * size[1] * width >= 240 * 320
            steps = max(2, args.steps // 2) if big and not cuda else args.steps
            warmup = 1 if big and not cuda else 2
            sec = bench_steps(
                device=device,
                width=width,
                size=size,
                batch=batch,
                loss=loss,
                amp=amp,
                steps=steps,
                warmup=warmup,
            )
            print(
                f"| {width} | {size[0]}x{size[1]} | {batch} | {loss} | {'on' if amp else 'off'}"
                f" | {sec:.3f} | {batch / sec:.3g} |",
                flush=True,
            )

    from sedift_data.testing import write_tiny_dataset

    with tempfile.TemporaryDirectory() as tmp:
        started = time.perf_counter()
        data = write_tiny_dataset(
            Path(tmp) / "data", n_per_split=(args.samples, 0, 0), size_hw=(480, 640)
        )
        print(
            f"\nloader: {args.samples} samples of 480x640 written in "
            f"{time.perf_counter() - started:.1f} s; batch 4, augmentation on, no cache\n"
        )
        print("| output size | workers | samples/s |")
        print("|---|---|---|")
        for out_size in (None, (96, 128)):
            for workers in (0, 1, 2):
                rate = bench_loader(data, size=out_size, workers=workers, batch=4)
                label = "480x640" if out_size is None else f"{out_size[0]}x{out_size[1]}"
                print(f"| {label} | {workers} | {rate:.1f} |", flush=True)


if __name__ == "__main__":
    main()
