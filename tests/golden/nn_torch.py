"""PyTorch twins of the genudc models (nn/): same structure, same parameter names (state_dict keys =
our named_parameters()), built from the same JSON model config (nn/config.h). Used by
tests/golden/make_golden_nn.py (golden fixtures) and by the PyTorch side of the training benchmark.

    import sys; sys.path.insert(0, "tests/golden"); import nn_torch
    cfg = json.load(open("configs/tiny-32.json"))["model"]      # or a preset written by genudc
    vae, unet, refiner = nn_torch.build_vae(cfg), nn_torch.build_diffusion(cfg), nn_torch.build_refiner(cfg)
    loss = nn_torch.vae_loss(vae, x, cfg)                      # training loss with a sampled z

Missing config keys take the defaults of nn/config.h (fill_defaults).
"""
import math

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F

def norm_groups(c, max_groups):
    for g in range(min(c, max_groups), 1, -1):
        if c % g == 0:
            return g
    return 1


def gn(c, max_groups):
    return nn.GroupNorm(norm_groups(c, max_groups), c, eps=1e-5)


class ResBlock(nn.Module):
    def __init__(self, cin, cout, temb, max_groups):
        super().__init__()
        self.norm1 = gn(cin, max_groups)
        self.conv1 = nn.Conv3d(cin, cout, 3, padding=1)
        if temb:
            self.temb_proj = nn.Linear(temb, cout)
        self.norm2 = gn(cout, max_groups)
        self.conv2 = nn.Conv3d(cout, cout, 3, padding=1)
        if cin != cout:
            self.skip = nn.Conv3d(cin, cout, 1)

    def forward(self, x, temb=None):
        h = self.conv1(F.silu(self.norm1(x)))
        if temb is not None:
            h = h + self.temb_proj(F.silu(temb))[:, :, None, None, None]
        h = self.conv2(F.silu(self.norm2(h)))
        return (self.skip(x) if hasattr(self, "skip") else x) + h


class Downsample(nn.Module):
    def __init__(self, c):
        super().__init__()
        self.conv = nn.Conv3d(c, c, 3, stride=2, padding=1)

    def forward(self, x):
        return self.conv(x)


class Upsample(nn.Module):
    def __init__(self, c):
        super().__init__()
        self.conv = nn.Conv3d(c, c, 3, padding=1)

    def forward(self, x):
        return self.conv(F.interpolate(x, scale_factor=2, mode="nearest"))


class AttentionBlock(nn.Module):
    def __init__(self, c, heads, max_groups):
        super().__init__()
        self.c, self.heads = c, heads
        self.norm = gn(c, max_groups)
        self.qkv = nn.Conv3d(c, 3 * c, 1)
        self.proj = nn.Conv3d(c, c, 1)

    def forward(self, x):
        n, c, d, h, w = x.shape
        t, dh = d * h * w, c // self.heads
        qkv = self.qkv(self.norm(x))
        q, k, v = (qkv[:, i * c:(i + 1) * c].reshape(n * self.heads, dh, t) for i in range(3))
        att = torch.softmax(torch.einsum("bci,bcj->bij", q, k) / math.sqrt(dh), dim=-1)  # (B, T, T)
        a = torch.einsum("bij,bcj->bci", att, v).reshape(n, c, d, h, w)
        return x + self.proj(a)


def timestep_embedding(t, dim):
    half = dim // 2
    freqs = torch.exp(-math.log(10000.0) * torch.arange(half, dtype=torch.float64) / half)
    args = t.double()[:, None] * freqs[None]
    return torch.cat([torch.cos(args), torch.sin(args)], dim=1).float()


class TimeEmbedding(nn.Module):
    def __init__(self, base, temb):
        super().__init__()
        self.base = base
        self.lin1 = nn.Linear(base, temb)
        self.lin2 = nn.Linear(temb, temb)

    def forward(self, t):
        return self.lin2(F.silu(self.lin1(timestep_embedding(t, self.base))))


class Level(nn.Module):
    pass


class Group(nn.Module):
    pass


class UNet3d(nn.Module):
    def __init__(self, cfg, cin, cout, res, timed):
        super().__init__()
        base, mults, nrb, mg = cfg["base_channels"], cfg["channel_mults"], cfg["num_res_blocks"], cfg["max_groups"]
        heads, attn_res = cfg["heads"], cfg["attention_resolutions"]
        temb = 4 * base if timed else 0
        if timed:
            self.time_embed = TimeEmbedding(base, temb)
        ch = base * mults[0]
        self.conv_in = nn.Conv3d(cin, ch, 3, padding=1)
        skips, ext = [ch], res
        self.down = nn.ModuleList()
        for l, m in enumerate(mults):
            lv = Level()
            out = base * m
            lv.res = nn.ModuleList()
            if ext in attn_res:
                lv.attn = nn.ModuleList()
            for _ in range(nrb):
                lv.res.append(ResBlock(ch, out, temb, mg))
                ch = out
                if hasattr(lv, "attn"):
                    lv.attn.append(AttentionBlock(ch, heads, mg))
                skips.append(ch)
            if l + 1 < len(mults):
                lv.down = Downsample(ch)
                skips.append(ch)
                ext //= 2
            self.down.append(lv)
        self.mid = Group()
        self.mid.res1 = ResBlock(ch, ch, temb, mg)
        if cfg["mid_attention"]:
            self.mid.attn = AttentionBlock(ch, heads, mg)
        self.mid.res2 = ResBlock(ch, ch, temb, mg)
        self.up = nn.ModuleList()
        for l in reversed(range(len(mults))):
            lv = Level()
            out = base * mults[l]
            lv.res = nn.ModuleList()
            if ext in attn_res:
                lv.attn = nn.ModuleList()
            for _ in range(nrb + 1):
                lv.res.append(ResBlock(ch + skips.pop(), out, temb, mg))
                ch = out
                if hasattr(lv, "attn"):
                    lv.attn.append(AttentionBlock(ch, heads, mg))
            if l > 0:
                lv.up = Upsample(ch)
                ext *= 2
            self.up.append(lv)
        self.norm_out = gn(ch, mg)
        self.conv_out = nn.Conv3d(ch, cout, 3, padding=1)
        for m in self.modules():  # zero-initialised projections / outputs, as nn/blocks.cpp, nn/unet.cpp
            if isinstance(m, AttentionBlock):
                nn.init.zeros_(m.proj.weight), nn.init.zeros_(m.proj.bias)
            if isinstance(m, ResBlock) and cfg["zero_init_out"]:
                nn.init.zeros_(m.conv2.weight), nn.init.zeros_(m.conv2.bias)
        if cfg["zero_init_out"]:
            nn.init.zeros_(self.conv_out.weight), nn.init.zeros_(self.conv_out.bias)

    def forward(self, x, t=None):
        temb = self.time_embed(t) if hasattr(self, "time_embed") else None
        h = self.conv_in(x)
        skips = [h]
        for lv in self.down:
            for i, rb in enumerate(lv.res):
                h = rb(h, temb)
                if hasattr(lv, "attn"):
                    h = lv.attn[i](h)
                skips.append(h)
            if hasattr(lv, "down"):
                h = lv.down(h)
                skips.append(h)
        h = self.mid.res1(h, temb)
        if hasattr(self.mid, "attn"):
            h = self.mid.attn(h)
        h = self.mid.res2(h, temb)
        for lv in self.up:
            for i, rb in enumerate(lv.res):
                h = rb(torch.cat([h, skips.pop()], dim=1), temb)
                if hasattr(lv, "attn"):
                    h = lv.attn[i](h)
            if hasattr(lv, "up"):
                h = lv.up(h)
        return self.conv_out(F.silu(self.norm_out(h)))


class VaeEncoder(nn.Module):
    def __init__(self, v, cin):
        super().__init__()
        base, mults, nrb, mg = v["base_channels"], v["channel_mults"], v["num_res_blocks"], v["max_groups"]
        ch = base * mults[0]
        self.conv_in = nn.Conv3d(cin, ch, 3, padding=1)
        self.down = nn.ModuleList()
        for l, m in enumerate(mults):
            lv = Level()
            lv.res = nn.ModuleList()
            for _ in range(nrb):
                lv.res.append(ResBlock(ch, base * m, 0, mg))
                ch = base * m
            if l + 1 < len(mults):
                lv.down = Downsample(ch)
            self.down.append(lv)
        self.mid = Group()
        self.mid.res1 = ResBlock(ch, ch, 0, mg)
        self.mid.res2 = ResBlock(ch, ch, 0, mg)
        self.norm_out = gn(ch, mg)
        self.conv_out = nn.Conv3d(ch, 2 * v["latent_channels"], 3, padding=1)

    def forward(self, x):
        h = self.conv_in(x)
        for lv in self.down:
            for rb in lv.res:
                h = rb(h)
            if hasattr(lv, "down"):
                h = lv.down(h)
        h = self.mid.res2(self.mid.res1(h))
        return self.conv_out(F.silu(self.norm_out(h)))


class VaeDecoder(nn.Module):
    def __init__(self, v, cout):
        super().__init__()
        base, mults, nrb, mg = v["base_channels"], v["channel_mults"], v["num_res_blocks"], v["max_groups"]
        ch = base * mults[-1]
        self.conv_in = nn.Conv3d(v["latent_channels"], ch, 3, padding=1)
        self.mid = Group()
        self.mid.res1 = ResBlock(ch, ch, 0, mg)
        self.mid.res2 = ResBlock(ch, ch, 0, mg)
        self.up = nn.ModuleList()
        for l in reversed(range(len(mults))):
            lv = Level()
            lv.res = nn.ModuleList()
            for _ in range(nrb):
                lv.res.append(ResBlock(ch, base * mults[l], 0, mg))
                ch = base * mults[l]
            if l > 0:
                lv.up = Upsample(ch)
            self.up.append(lv)
        self.norm_out = gn(ch, mg)
        self.conv_out = nn.Conv3d(ch, cout, 3, padding=1)

    def forward(self, z):
        h = self.mid.res2(self.mid.res1(self.conv_in(z)))
        for lv in self.up:
            for rb in lv.res:
                h = rb(h)
            if hasattr(lv, "up"):
                h = lv.up(h)
        return self.conv_out(F.silu(self.norm_out(h)))


class Vae(nn.Module):
    def __init__(self, cfg):
        super().__init__()
        cin = 6 if cfg["joint_fv"] else 3
        self.encoder = VaeEncoder(cfg["vae"], cin)
        self.decoder = VaeDecoder(cfg["vae"], cin)


def vertex_mask(f):
    """Independent of the C++ loops: a cube carries a vertex iff one of its 12 edges is flagged."""
    fl = np.pad((f > 0), ((0, 0), (0, 0), (0, 1), (0, 1), (0, 1)))  # edges outside the array: unflagged
    X = f.shape[2]
    s = lambda a, b, c: (slice(a, a + X), slice(b, b + X), slice(c, c + X))
    m = np.zeros((f.shape[0], X, X, X), bool)
    for d in [(0, 0, 0), (0, 1, 0), (0, 0, 1), (0, 1, 1)]:
        m |= fl[(slice(None), 0) + s(*d)]
    for d in [(0, 0, 0), (1, 0, 0), (0, 0, 1), (1, 0, 1)]:
        m |= fl[(slice(None), 1) + s(*d)]
    for d in [(0, 0, 0), (1, 0, 0), (0, 1, 0), (1, 1, 0)]:
        m |= fl[(slice(None), 2) + s(*d)]
    return m[:, None].astype(np.float32)



VAE_DEFAULTS = {"latent_channels": 64, "base_channels": 32, "channel_mults": [1, 2, 4], "num_res_blocks": 1,
                "max_groups": 32, "kl_weight": 1e-6}
UNET_DEFAULTS = {"base_channels": 64, "channel_mults": [1, 2, 4], "num_res_blocks": 2, "attention_resolutions": [],
                 "heads": 1, "max_groups": 32, "zero_init_out": True, "mid_attention": True}


def fill_defaults(cfg):
    out = {"resolution": cfg.get("resolution", 64), "joint_fv": cfg.get("joint_fv", False)}
    out["vae"] = {**VAE_DEFAULTS, **cfg.get("vae", {})}
    out["diffusion"] = {**UNET_DEFAULTS, **cfg.get("diffusion", {})}
    out["refiner"] = {**UNET_DEFAULTS, **cfg.get("refiner", {})}
    return out


def latent_resolution(cfg):
    cfg = fill_defaults(cfg)
    return cfg["resolution"] >> (len(cfg["vae"]["channel_mults"]) - 1)


def build_vae(cfg):
    return Vae(fill_defaults(cfg))


def build_diffusion(cfg):
    cfg = fill_defaults(cfg)
    c = cfg["vae"]["latent_channels"]
    return UNet3d(cfg["diffusion"], c, c, latent_resolution(cfg), True)


def build_refiner(cfg):
    cfg = fill_defaults(cfg)
    return UNet3d(cfg["refiner"], 3, 3, cfg["resolution"], False)


def vae_encode(vae, x):
    """(mu, logvar) with logvar clamped to [-30, 20], as Vae::encode."""
    c = vae.decoder.conv_in.in_channels
    mom = vae.encoder(x)
    return mom[:, :c], mom[:, c:].clamp(-30, 20)


def vae_loss(vae, x, cfg, mu_only=False):
    """Vae::loss: mse(decode(z), x) + kl_weight * mean KL, z = mu + exp(logvar / 2) * eps (or mu)."""
    mu, logvar = vae_encode(vae, x)
    z = mu if mu_only else mu + torch.exp(0.5 * logvar) * torch.randn_like(mu)
    kl = (0.5 * (mu ** 2 + logvar.exp() - 1 - logvar)).mean()
    return F.mse_loss(vae.decoder(z), x) + fill_defaults(cfg)["vae"]["kl_weight"] * kl


def refiner_loss(pred, target, mask):
    return ((pred - target) ** 2 * mask).sum() / (3 * mask.sum()).clamp(min=1)
