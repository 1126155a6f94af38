"""A speed index of this machine, measured beside every time figure.

These machines vary about 3x from day to day, so a time figure means little alone: each one
is reported with the updates per second of a fixed torch loop measured in the same run
(one thread, a 128 x 128 MLP, minibatch 128, Adam), and a time can be scaled by the ratio
of two indices to compare runs made on different days.
"""

from __future__ import annotations

import time

import torch
from torch import nn


def speed_index(seconds: float = 1.0) -> float:
    """Updates per second of the fixed loop (after a warm-up), on one torch thread."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        gen = torch.Generator().manual_seed(0)
        net = nn.Sequential(nn.Linear(256, 128), nn.ReLU(), nn.Linear(128, 128), nn.ReLU())
        head = nn.Linear(128, 4)
        params = [*net.parameters(), *head.parameters()]
        opt = torch.optim.Adam(params, lr=1e-3)
        x = torch.randn(128, 256, generator=gen)
        y = torch.randn(128, 4, generator=gen)

        def update() -> None:
            loss = nn.functional.smooth_l1_loss(head(net(x)), y)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()

        for _ in range(20):
            update()
        n, start = 0, time.perf_counter()
        while (elapsed := time.perf_counter() - start) < seconds:
            update()
            n += 1
        return n / elapsed
    finally:
        torch.set_num_threads(threads)
