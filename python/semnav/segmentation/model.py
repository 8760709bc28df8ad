"""The ENet-derived segmentation network (PyTorch; imported for training and export only).

Seven stages as in the paper: 1-5 encode, 6-7 decode. Stage 1 is ENet's initial block (a 3x3
stride-2 convolution beside a 2x2 max-pool) and a downsampling bottleneck; every other layer is
a bottleneck (1x1 reduce, main convolution, 1x1 expand, batch norm, PReLU, spatial dropout,
residual), downsampling ones keep their max-pool indices for the decoder's unpooling. Stages
3-5 repeat stage 2's layer order (regular, dilated 2, asymmetric 5, dilated 4, regular,
dilated 8, asymmetric 5, dilated 16) - one stage more than ENet, the paper's change; the number
of repeated stages is configurable.
"""

from __future__ import annotations

import torch
from torch import nn
from torch.nn import functional as F

STAGE_PATTERN = ("regular", "dilated2", "asymmetric5", "dilated4", "regular", "dilated8", "asymmetric5", "dilated16")


class InitialBlock(nn.Module):
    def __init__(self, out_channels: int = 16) -> None:
        super().__init__()
        self.conv = nn.Conv2d(3, out_channels - 3, 3, stride=2, padding=1, bias=False)
        self.pool = nn.MaxPool2d(2, stride=2)
        self.bn = nn.BatchNorm2d(out_channels)
        self.act = nn.PReLU(out_channels)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.act(self.bn(torch.cat([self.conv(x), self.pool(x)], dim=1)))


def _main_conv(kind: str, channels: int) -> nn.Module:
    if kind == "regular":
        return nn.Conv2d(channels, channels, 3, padding=1, bias=False)
    if kind.startswith("dilated"):
        d = int(kind[len("dilated") :])
        return nn.Conv2d(channels, channels, 3, padding=d, dilation=d, bias=False)
    if kind.startswith("asymmetric"):
        k = int(kind[len("asymmetric") :])
        return nn.Sequential(
            nn.Conv2d(channels, channels, (k, 1), padding=(k // 2, 0), bias=False),
            nn.Conv2d(channels, channels, (1, k), padding=(0, k // 2), bias=False),
        )
    raise ValueError(f"unknown bottleneck kind '{kind}'")


def _branch(reduce: nn.Module, main: nn.Module, inner: int, out_channels: int, dropout: float) -> nn.Sequential:
    """The bottleneck branch: reduce, BN, PReLU, main convolution, BN, PReLU, 1x1 expand, BN,
    spatial dropout (the same layer order, so the same parameter names, in every bottleneck)."""
    return nn.Sequential(
        reduce,
        nn.BatchNorm2d(inner),
        nn.PReLU(inner),
        main,
        nn.BatchNorm2d(inner),
        nn.PReLU(inner),
        nn.Conv2d(inner, out_channels, 1, bias=False),
        nn.BatchNorm2d(out_channels),
        nn.Dropout2d(dropout),
    )


class Bottleneck(nn.Module):
    """Regular / dilated / asymmetric bottleneck with an identity residual."""

    def __init__(self, channels: int, kind: str = "regular", dropout: float = 0.1) -> None:
        super().__init__()
        inner = channels // 4
        self.branch = _branch(nn.Conv2d(channels, inner, 1, bias=False), _main_conv(kind, inner), inner, channels, dropout)
        self.act = nn.PReLU(channels)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.act(x + self.branch(x))


class DownsamplingBottleneck(nn.Module):
    """Halves the resolution; returns the max-pool indices for the matching unpooling."""

    def __init__(self, in_channels: int, out_channels: int, dropout: float) -> None:
        super().__init__()
        inner = in_channels // 4
        self.pool = nn.MaxPool2d(2, stride=2, return_indices=True)
        self.extra = out_channels - in_channels
        self.branch = _branch(
            nn.Conv2d(in_channels, inner, 2, stride=2, bias=False),
            nn.Conv2d(inner, inner, 3, padding=1, bias=False),
            inner, out_channels, dropout,
        )
        self.act = nn.PReLU(out_channels)

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        main, indices = self.pool(x)
        main = F.pad(main, (0, 0, 0, 0, 0, self.extra))  # zero channels up to out_channels
        return self.act(main + self.branch(x)), indices


class UpsamplingBottleneck(nn.Module):
    def __init__(self, in_channels: int, out_channels: int, dropout: float) -> None:
        super().__init__()
        inner = in_channels // 4
        self.main = nn.Sequential(nn.Conv2d(in_channels, out_channels, 1, bias=False), nn.BatchNorm2d(out_channels))
        self.unpool = nn.MaxUnpool2d(2, stride=2)
        self.branch = _branch(
            nn.Conv2d(in_channels, inner, 1, bias=False),
            nn.ConvTranspose2d(inner, inner, 3, stride=2, padding=1, output_padding=1, bias=False),
            inner, out_channels, dropout,
        )
        self.act = nn.PReLU(out_channels)

    def forward(self, x: torch.Tensor, indices: torch.Tensor) -> torch.Tensor:
        main = self.unpool(self.main(x), indices)  # sizes are multiples of 8: exactly 2x
        return self.act(main + self.branch(x))


class ENetS(nn.Module):
    """The seven-stage network; `repeated_stages` is how many stages after stage 2 repeat its
    layer order (ENet: 1, the paper: 3, i.e. stages 3-5). Input height and width must be
    multiples of 8."""

    def __init__(self, num_classes: int, repeated_stages: int = 3, encoder_dropout: float = 0.1) -> None:
        super().__init__()
        self.num_classes = num_classes
        self.initial = InitialBlock(16)
        self.down1 = DownsamplingBottleneck(16, 64, 0.01)
        self.stage1 = nn.Sequential(*[Bottleneck(64, "regular", 0.01) for _ in range(4)])
        self.down2 = DownsamplingBottleneck(64, 128, encoder_dropout)
        stages = [nn.Sequential(*[Bottleneck(128, k, encoder_dropout) for k in STAGE_PATTERN])]
        for _ in range(repeated_stages):
            stages.append(nn.Sequential(*[Bottleneck(128, k, encoder_dropout) for k in STAGE_PATTERN]))
        self.encoder = nn.Sequential(*stages)  # stages 2 (after down2) .. 2 + repeated_stages
        self.up6 = UpsamplingBottleneck(128, 64, encoder_dropout)
        self.stage6 = nn.Sequential(Bottleneck(64, "regular", encoder_dropout), Bottleneck(64, "regular", encoder_dropout))
        self.up7 = UpsamplingBottleneck(64, 16, encoder_dropout)
        self.stage7 = Bottleneck(16, "regular", encoder_dropout)
        self.classifier = nn.ConvTranspose2d(16, num_classes, 3, stride=2, padding=1, output_padding=1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = self.initial(x)
        x, i1 = self.down1(x)
        x = self.stage1(x)
        x, i2 = self.down2(x)
        x = self.encoder(x)
        x = self.stage6(self.up6(x, i2))
        x = self.stage7(self.up7(x, i1))
        return self.classifier(x)


class LabelsAndConfidence(nn.Module):
    """Export head: class id (uint8) and softmax confidence (float32) per pixel."""

    def __init__(self, model: nn.Module) -> None:
        super().__init__()
        self.model = model

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        probabilities = torch.softmax(self.model(x), dim=1)
        confidence, labels = probabilities.max(dim=1)
        return labels.to(torch.uint8), confidence


def count_parameters(model: nn.Module) -> int:
    return sum(p.numel() for p in model.parameters())


def count_flops(model: nn.Module, height: int, width: int) -> int:
    """Multiply-accumulates x 2 of the convolutions for one image (hooks, no extra library)."""
    total = 0

    def hook(module: nn.Module, inputs, output) -> None:
        nonlocal total
        out = output[0] if isinstance(output, tuple) else output
        if isinstance(module, nn.ConvTranspose2d):
            x = inputs[0]
            k = module.kernel_size[0] * module.kernel_size[1]
            total += 2 * x.numel() * k * module.out_channels // module.groups
        else:
            k = module.kernel_size[0] * module.kernel_size[1]
            total += 2 * out.numel() * k * module.in_channels // module.groups

    handles = [m.register_forward_hook(hook) for m in model.modules() if isinstance(m, (nn.Conv2d, nn.ConvTranspose2d))]
    was_training = model.training
    model.eval()
    with torch.no_grad():
        model(torch.zeros(1, 3, height, width))
    model.train(was_training)
    for h in handles:
        h.remove()
    return total
