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

from semnav.errors import ConfigError

STAGE_PATTERN = (
    "regular",
    "dilated2",
    "asymmetric5",
    "dilated4",
    "regular",
    "dilated8",
    "asymmetric5",
    "dilated16",
)


class InstanceBatchNorm(nn.Module):
    """IBN-a (Pan et al., ECCV 2018): instance norm on the first half of the channels, batch
    norm on the rest. Per-image statistics in the shallow layers remove an image's own contrast
    and colour cast (a street at dusk, another camera), which the training sequences' batch
    statistics cannot; the other half keeps what batch norm carries."""

    def __init__(self, channels: int) -> None:
        super().__init__()
        self.half = channels // 2
        self.instance = nn.InstanceNorm2d(self.half, affine=True)
        self.batch = nn.BatchNorm2d(channels - self.half)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        first, rest = torch.split(x, [self.half, x.shape[1] - self.half], dim=1)
        return torch.cat([self.instance(first), self.batch(rest)], dim=1)


def _norm(channels: int, instance: bool) -> nn.Module:
    return InstanceBatchNorm(channels) if instance else nn.BatchNorm2d(channels)


class InitialBlock(nn.Module):
    def __init__(self, out_channels: int = 16, instance_norm: bool = False) -> None:
        super().__init__()
        self.conv = nn.Conv2d(3, out_channels - 3, 3, stride=2, padding=1, bias=False)
        self.pool = nn.MaxPool2d(2, stride=2)
        self.bn = _norm(out_channels, instance_norm)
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


def _branch(
    reduce: nn.Module,
    main: nn.Module,
    inner: int,
    out_channels: int,
    dropout: float,
    instance_norm: bool = False,
) -> nn.Sequential:
    """The bottleneck branch: reduce, BN, PReLU, main convolution, BN, PReLU, 1x1 expand, BN,
    spatial dropout (the same layer order, so the same parameter names, in every bottleneck).
    `instance_norm`: the first BN is IBN-a's half instance norm."""
    return nn.Sequential(
        reduce,
        _norm(inner, instance_norm),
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

    def __init__(
        self,
        channels: int,
        kind: str = "regular",
        dropout: float = 0.1,
        instance_norm: bool = False,
    ) -> None:
        super().__init__()
        inner = channels // 4
        self.branch = _branch(
            nn.Conv2d(channels, inner, 1, bias=False),
            _main_conv(kind, inner),
            inner,
            channels,
            dropout,
            instance_norm,
        )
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
            inner,
            out_channels,
            dropout,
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
        self.main = nn.Sequential(
            nn.Conv2d(in_channels, out_channels, 1, bias=False), nn.BatchNorm2d(out_channels)
        )
        self.unpool = nn.MaxUnpool2d(2, stride=2)
        self.branch = _branch(
            nn.Conv2d(in_channels, inner, 1, bias=False),
            nn.ConvTranspose2d(inner, inner, 3, stride=2, padding=1, output_padding=1, bias=False),
            inner,
            out_channels,
            dropout,
        )
        self.act = nn.PReLU(out_channels)

    def forward(self, x: torch.Tensor, indices: torch.Tensor) -> torch.Tensor:
        main = self.unpool(self.main(x), indices)  # sizes are multiples of 8: exactly 2x
        return self.act(main + self.branch(x))


ENET_CHANNELS = (16, 64, 128)


def check_channels(channels: tuple[int, int, int]) -> tuple[int, int, int]:
    """Channels of stage 1's input, stage 1 and stages 2-5 (ENet: 16, 64, 128). Each must be a
    multiple of 4 (a bottleneck's inner width is a quarter) and non-decreasing, and the first at
    least 8 so the initial block convolves more channels than the 3 it pools."""
    c1, c2, c3 = (int(c) for c in channels)
    if c1 < 8 or any(c % 4 for c in (c1, c2, c3)) or not c1 <= c2 <= c3:
        raise ConfigError(
            f"channels {channels}: need multiples of 4, non-decreasing, the first at least 8"
        )
    return c1, c2, c3


class ENetS(nn.Module):
    """The seven-stage network; `repeated_stages` is how many stages after stage 2 repeat its
    layer order (ENet: 1, the paper: 3, i.e. stages 3-5); `channels` are the widths of the
    initial block, stage 1 and stages 2-5 (ENet's 16 / 64 / 128 by default); `instance_norm`
    puts IBN-a's half instance norm in the initial block and stage 1's bottlenecks (the shallow
    layers, where appearance lives). Input height and width must be multiples of 8."""

    def __init__(
        self,
        num_classes: int,
        repeated_stages: int = 3,
        encoder_dropout: float = 0.1,
        channels: tuple[int, int, int] = ENET_CHANNELS,
        instance_norm: bool = False,
    ) -> None:
        super().__init__()
        self.num_classes = num_classes
        c1, c2, c3 = check_channels(channels)
        self.initial = InitialBlock(c1, instance_norm)
        self.down1 = DownsamplingBottleneck(c1, c2, 0.01)
        self.stage1 = nn.Sequential(
            *[Bottleneck(c2, "regular", 0.01, instance_norm) for _ in range(4)]
        )
        self.down2 = DownsamplingBottleneck(c2, c3, encoder_dropout)
        stages = [nn.Sequential(*[Bottleneck(c3, k, encoder_dropout) for k in STAGE_PATTERN])]
        for _ in range(repeated_stages):
            stages.append(
                nn.Sequential(*[Bottleneck(c3, k, encoder_dropout) for k in STAGE_PATTERN])
            )
        self.encoder = nn.Sequential(*stages)  # stages 2 (after down2) .. 2 + repeated_stages
        self.up6 = UpsamplingBottleneck(c3, c2, encoder_dropout)
        self.stage6 = nn.Sequential(
            Bottleneck(c2, "regular", encoder_dropout), Bottleneck(c2, "regular", encoder_dropout)
        )
        self.up7 = UpsamplingBottleneck(c2, c1, encoder_dropout)
        self.stage7 = Bottleneck(c1, "regular", encoder_dropout)
        self.classifier = nn.ConvTranspose2d(
            c1, num_classes, 3, stride=2, padding=1, output_padding=1
        )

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
    """Export head: class id (uint8) and softmax confidence (float32) per pixel.

    The top class's softmax probability is 1 / sum_c exp(l_c - l_max): the same number as
    max(softmax(l)) without normalising every channel (ONNX Runtime's channel-axis Softmax cost
    a third of the whole inference)."""

    def __init__(self, model: nn.Module) -> None:
        super().__init__()
        self.model = model

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        logits = self.model(x)
        top, labels = logits.max(dim=1, keepdim=True)
        confidence = 1.0 / torch.exp(logits - top).sum(dim=1)
        return labels[:, 0].to(torch.uint8), confidence


class ConvolutionFormPReLU(nn.Module):
    """PReLU written as a * x + (1 - a) * relu(x) with both products as depthwise 1x1
    convolutions: the same function, but ONNX Runtime keeps it in its blocked convolution layout
    and fuses the sum. Its own PRelu kernel forces a layout reorder around every call and cost
    20 % of the inference; relu(x) - a * relu(-x) in element-wise operators still cost 12 %."""

    def __init__(self, prelu: nn.PReLU) -> None:
        super().__init__()
        slope = prelu.weight.detach().clone()
        self.channels = slope.numel()
        self.register_buffer("negative", slope.view(-1, 1, 1, 1))
        self.register_buffer("positive", (1.0 - slope).view(-1, 1, 1, 1))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return F.conv2d(x, self.negative, groups=self.channels) + F.conv2d(
            F.relu(x), self.positive, groups=self.channels
        )


def for_export(model: nn.Module) -> nn.Module:
    """The model with every PReLU in its export form (in place; the weights are unchanged)."""
    for name, child in model.named_children():
        if isinstance(child, nn.PReLU):
            setattr(model, name, ConvolutionFormPReLU(child))
        else:
            for_export(child)
    return model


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

    handles = [
        m.register_forward_hook(hook)
        for m in model.modules()
        if isinstance(m, (nn.Conv2d, nn.ConvTranspose2d))
    ]
    was_training = model.training
    model.eval()
    with torch.no_grad():
        model(torch.zeros(1, 3, height, width))
    model.train(was_training)
    for h in handles:
        h.remove()
    return total
