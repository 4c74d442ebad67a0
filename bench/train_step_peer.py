#!/usr/bin/python3
"""The peer of BM_train_step (bench/bench_train.cpp): one training step of
hoplan-r18-small (ResNet-18 at width 0.5 on 6 channels, the thin UNet neck, the three
heads; host/nn/network.h) in PyTorch's Python API, as a PyTorch user would write it:
nn.Modules, channels-last, the losses of eq. 6-9 in tensor ops, Adam.

    /usr/bin/python3 bench/train_step_peer.py [--batch 8] [--threads 2] [--steps 6]
"""
import argparse
import time

import torch
import torch.nn as nn
import torch.nn.functional as F


class Basic(nn.Module):
    def __init__(self, cin, planes, stride):
        super().__init__()
        self.conv1 = nn.Conv2d(cin, planes, 3, stride, 1, bias=False)
        self.bn1 = nn.BatchNorm2d(planes)
        self.conv2 = nn.Conv2d(planes, planes, 3, 1, 1, bias=False)
        self.bn2 = nn.BatchNorm2d(planes)
        self.down = None
        if stride != 1 or cin != planes:
            self.down = nn.Sequential(nn.Conv2d(cin, planes, 1, stride, bias=False), nn.BatchNorm2d(planes))

    def forward(self, x):
        y = F.relu(self.bn1(self.conv1(x)))
        y = self.bn2(self.conv2(y))
        return F.relu(y + (self.down(x) if self.down is not None else x))


class Hoplan(nn.Module):
    """hoplan-r18-small: widths 32/64/128/256, neck 16/24/32/48/64, full 16, heat 8."""

    def __init__(self, steps=16):
        super().__init__()
        w = [32, 64, 128, 256]
        self.conv1 = nn.Conv2d(6, 32, 7, 2, 3, bias=False)
        self.bn1 = nn.BatchNorm2d(32)
        layers, cin = [], 32
        for s, planes in enumerate(w):
            blocks = [Basic(cin, planes, 1 if s == 0 else 2), Basic(planes, planes, 1)]
            layers.append(nn.Sequential(*blocks))
            cin = planes
        self.layers = nn.ModuleList(layers)
        neck = [16, 24, 32, 48, 64]
        self.lateral = nn.ModuleList(nn.Conv2d(c, n, 1) for c, n in zip([32] + w, neck))
        self.fuse = nn.ModuleList(nn.Conv2d(neck[i + 1] + neck[i], neck[i], 3, 1, 1) for i in range(4))
        self.full = nn.Conv2d(16, 16, 3, 1, 1)
        self.heat = nn.Conv2d(16, 8, 3, 1, 1)
        self.occupancy = nn.Conv2d(16, steps, 1)
        self.heatmap = nn.Conv2d(8, steps, 1)
        self.fc1 = nn.Linear(256, 64)
        self.fc2 = nn.Linear(64, 3 * steps)

    def forward(self, x):
        up = lambda t: F.interpolate(t, scale_factor=2, mode="bilinear", align_corners=False)
        c = [F.relu(self.bn1(self.conv1(x)))]
        x = F.max_pool2d(c[0], 3, 2, 1)
        for layer in self.layers:
            x = layer(x)
            c.append(x)
        lat = [F.relu(l(f)) for l, f in zip(self.lateral, c)]
        level = lat[4]
        for i in range(3, -1, -1):
            level = F.relu(self.fuse[i](torch.cat([up(level), lat[i]], 1)))
        full = F.relu(self.full(up(level)))
        heat = F.relu(self.heat(up(full)))
        traj = self.fc2(F.relu(self.fc1(c[4].mean((2, 3))))) * 10.0
        return traj, self.heatmap(heat), self.occupancy(full)


def losses(traj, heat_logits, occ_logits, traj_t, heat_t, occ_t, alpha=-2.0):
    steps = traj.shape[1] // 3
    w = torch.exp(torch.arange(1, steps + 1, dtype=torch.float32) / (alpha * steps))
    imi = ((traj - traj_t).abs().view(traj.shape[0], steps, 3).sum(2) * w).sum(1).mean()
    pos = heat_t.eq(1).float()
    p = torch.sigmoid(heat_logits)
    focal = (-(1 - p) ** 2 * F.logsigmoid(heat_logits) * pos
             - (1 - heat_t) ** 4 * p ** 2 * F.logsigmoid(-heat_logits) * (1 - pos))
    hm = (focal.sum((2, 3)) / pos.sum((2, 3)).clamp_min(1)).sum(1).mean()
    occ = F.binary_cross_entropy_with_logits(occ_logits, occ_t, reduction="none").mean((2, 3)).sum(1).mean()
    return imi + hm + 100 * occ


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--batch", type=int, default=8)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--steps", type=int, default=6)
    a = ap.parse_args()
    torch.set_num_threads(a.threads)
    torch.manual_seed(0)
    cl = torch.channels_last
    model = Hoplan().to(memory_format=cl)
    opt = torch.optim.Adam(model.parameters(), lr=2e-4, weight_decay=5e-4)
    b = a.batch
    x = torch.rand(b, 6, 224, 224).contiguous(memory_format=cl)
    traj_t = torch.randn(b, 48) * 10
    heat_t = torch.zeros(b, 16, 448, 448).contiguous(memory_format=cl)
    for t in range(16):
        heat_t[:, t, 224 - 4 * t, 224] = 1
    occ_t = (torch.rand(b, 16, 224, 224) > 0.97).float()
    times = []
    for i in range(a.steps + 2):
        t0 = time.perf_counter()
        loss = losses(*model(x), traj_t, heat_t, occ_t)
        opt.zero_grad()
        loss.backward()
        opt.step()
        times.append(time.perf_counter() - t0)
    timed = sorted(times[2:])  # two warm-up steps, as BM_train_step
    best = timed[len(timed) // 2]
    print(f"pytorch python train step: batch {b}, threads {a.threads}: median {best * 1e3:.0f} ms, "
          f"{b / best:.1f} samples/s (torch {torch.__version__})")


if __name__ == "__main__":
    main()
