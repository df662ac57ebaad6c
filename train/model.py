"""YOLOv4-tiny (CSPDarknet53-tiny backbone, two YOLO heads at strides 32 and 16, three anchors
each) with a width multiplier. Width 1.0 is the original network (32 ... 512 channels)."""

import torch
import torch.nn as nn


def ch(c, width):
    return max(8, int(round(c * width / 8)) * 8)


class Conv(nn.Module):
    """Convolution, batch norm, leaky ReLU 0.1 (Darknet's `[convolutional]`)."""

    def __init__(self, cin, cout, k, s=1):
        super().__init__()
        self.conv = nn.Conv2d(cin, cout, k, s, k // 2, bias=False)
        self.bn = nn.BatchNorm2d(cout, momentum=0.03, eps=1e-4)
        self.act = nn.LeakyReLU(0.1, inplace=True)

    def forward(self, x):
        return self.act(self.bn(self.conv(x)))


class CspBlock(nn.Module):
    """The tiny CSP block: conv, keep the second half of the channels (Darknet `groups=2
    group_id=1`), two convs, concat, 1×1 conv, concat with the block's first conv, max-pool."""

    def __init__(self, cin, c):
        super().__init__()
        self.c1 = Conv(cin, c, 3)
        self.c2 = Conv(c // 2, c // 2, 3)
        self.c3 = Conv(c // 2, c // 2, 3)
        self.c4 = Conv(c, c, 1)
        self.pool = nn.MaxPool2d(2, 2)

    def forward(self, x):
        x = self.c1(x)
        half = x[:, x.shape[1] // 2 :]
        a = self.c2(half)
        b = self.c3(a)
        feat = self.c4(torch.cat([b, a], 1))
        return self.pool(torch.cat([x, feat], 1)), feat


class YoloV4Tiny(nn.Module):
    def __init__(self, classes=1, width=1.0):
        super().__init__()
        c32, c64, c128, c256, c512 = (ch(c, width) for c in (32, 64, 128, 256, 512))
        self.stem = nn.Sequential(Conv(3, c32, 3, 2), Conv(c32, c64, 3, 2))
        self.b1 = CspBlock(c64, c64)
        self.b2 = CspBlock(2 * c64, c128)
        self.b3 = CspBlock(2 * c128, c256)
        self.c5 = Conv(2 * c256, c512, 3)
        self.neck = Conv(c512, c256, 1)
        self.p5 = Conv(c256, c512, 3)
        self.head32 = nn.Conv2d(c512, 3 * (5 + classes), 1)
        self.lat = Conv(c256, c128, 1)
        self.up = nn.Upsample(scale_factor=2, mode="nearest")
        self.p4 = Conv(c128 + c256, c256, 3)
        self.head16 = nn.Conv2d(c256, 3 * (5 + classes), 1)
        self.classes = classes
        self.width = width

    def forward(self, x):
        x = self.stem(x)
        x, _ = self.b1(x)
        x, _ = self.b2(x)
        x, route = self.b3(x)
        x = self.neck(self.c5(x))
        out32 = self.head32(self.p5(x))
        y = torch.cat([self.up(self.lat(x)), route], 1)
        out16 = self.head16(self.p4(y))
        return out32, out16

    def init_biases(self, prior_obj=0.01):
        """Start with a low objectness everywhere (the usual YOLO prior)."""
        import math

        for head in (self.head32, self.head16):
            b = head.bias.view(3, -1)
            with torch.no_grad():
                b[:, 4].fill_(math.log(prior_obj / (1 - prior_obj)))
                b[:, 5:].fill_(0.0)
