#!/usr/bin/python3
"""Golden fixtures for the genudc models (nn/): PyTorch twins of our VAE, diffusion U-Net and
vertex-refiner U-Net (same structure, same parameter names), and AdamW / clip_grad_norm.

Writes tests/golden/nn_golden.safetensors (by hand: 8-byte LE header length + JSON + raw F32), holding
for each model its parameters (randomised, no zeros), input, outputs and every parameter gradient of a
fixed loss; the config JSON is in the metadata so the C++ test builds the same models.
Run: /usr/bin/python3 tests/golden/make_golden_nn.py   (Debian python3-torch; CI only reads the fixture)
"""
import json
import math
import os
import struct

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F

torch.manual_seed(1234)
torch.set_num_threads(1)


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
        h = self.mid.res2(self.mid.attn(self.mid.res1(h, temb)), temb)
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


tensors = {}


def put(name, t):
    a = t.detach().cpu().numpy() if torch.is_tensor(t) else t
    tensors[name] = np.array(a, dtype=np.float32, copy=True)  # a snapshot, not a view of a live tensor


def fnv1a(s):
    h = 2166136261
    for ch in s.encode():
        h = ((h ^ ch) * 16777619) & 0xFFFFFFFF
    return h


def golden_values(name, shape):
    """The parameter values, a formula of the name shared with tests/test_golden_nn.cpp (so the fixture
    holds no parameters): phase from FNV-1a(name), amplitude 1/sqrt(fan_in) for weights (rank >= 2),
    GroupNorm weights around 1, other vectors 0.2."""
    n = int(np.prod(shape))
    phase = (fnv1a(name) % 1000) * 0.01
    v = np.sin(0.7 * np.arange(n, dtype=np.float64) + phase)
    if len(shape) >= 2:
        v = v / math.sqrt(n // shape[0])
    elif name.endswith("weight"):  # GroupNorm
        v = 1.0 + 0.2 * v
    else:
        v = 0.2 * v
    return torch.from_numpy(v.astype(np.float32).reshape(shape))


def set_golden(model):
    with torch.no_grad():  # no zero-initialised weights, GroupNorm affine away from (1, 0)
        for name, p in model.named_parameters():
            p.copy_(golden_values(name, tuple(p.shape)))


def put_model(prefix, model):
    for name, p in model.named_parameters():
        put(prefix + ".grad." + name, p.grad)


CFG = {
    "resolution": 8, "joint_fv": False,
    "vae": {"latent_channels": 2, "base_channels": 2, "channel_mults": [1, 2, 2], "num_res_blocks": 1,
            "max_groups": 2, "kl_weight": 0.01},
    "diffusion": {"base_channels": 2, "channel_mults": [1, 2], "num_res_blocks": 1, "attention_resolutions": [2],
                  "heads": 2, "max_groups": 2, "zero_init_out": False},
    "refiner": {"base_channels": 2, "channel_mults": [1, 2], "num_res_blocks": 1, "attention_resolutions": [],
                "heads": 1, "max_groups": 2, "zero_init_out": False},
}
X, C = CFG["resolution"], CFG["vae"]["latent_channels"]

# VAE: loss = mse(decode(mu), x) + kl_weight * mean KL(mu, logvar) (no sampling: deterministic).
vae = Vae(CFG)
set_golden(vae)
x = torch.rand(1, 3, X, X, X) * 2 - 1
mom = vae.encoder(x)
mu, logvar = mom[:, :C], mom[:, C:].clamp(-30, 20)
recon = vae.decoder(mu)
kl = (0.5 * (mu ** 2 + logvar.exp() - 1 - logvar)).mean()
loss = F.mse_loss(recon, x) + CFG["vae"]["kl_weight"] * kl
loss.backward()
put("vae.x", x); put("vae.mu", mu); put("vae.logvar", logvar); put("vae.recon", recon); put("vae.loss", loss)
put_model("vae", vae)

# Diffusion U-Net: loss = <eps(x, t), R>.
r = X // 4
unet = UNet3d(CFG["diffusion"], C, C, r, True)
set_golden(unet)
xt = torch.randn(2, C, r, r, r)
t = torch.tensor([3.0, 517.0])
out = unet(xt, t)
proj = torch.randn_like(out)
(out * proj).sum().backward()
put("diffusion.x", xt); put("diffusion.t", t); put("diffusion.out", out); put("diffusion.proj", proj)
put_model("diffusion", unet)

# Refiner: F -> V, loss = masked MSE over the cubes that carry a vertex.
ref = UNet3d(CFG["refiner"], 3, 3, X, False)
set_golden(ref)
f = (torch.rand(1, 3, X, X, X) < 0.05).float() * 2 - 1
target = torch.rand(1, 3, X, X, X) * 2 - 1
mask = torch.from_numpy(vertex_mask(f.numpy()))
pred = ref(f)
rl = ((pred - target) ** 2 * mask).sum() / (3 * mask.sum())
rl.backward()
put("refiner.f", f); put("refiner.target", target); put("refiner.mask", mask); put("refiner.out", pred)
put("refiner.loss", rl)
put_model("refiner", ref)

# AdamW: 3 steps on two tensors with fresh gradients each step; then clip_grad_norm on fresh gradients.
p0, p1 = torch.randn(3, 4, requires_grad=True), torch.randn(5, requires_grad=True)
put("adamw.p0.init", p0); put("adamw.p1.init", p1)
opt = torch.optim.AdamW([p0, p1], lr=0.05, betas=(0.9, 0.999), eps=1e-8, weight_decay=0.1)
for s in range(3):
    g0, g1 = torch.randn(3, 4), torch.randn(5) * 3
    p0.grad, p1.grad = g0.clone(), g1.clone()
    opt.step()
    put(f"adamw.step{s}.g0", g0); put(f"adamw.step{s}.g1", g1)
    put(f"adamw.step{s}.p0", p0); put(f"adamw.step{s}.p1", p1)
put("adamw.m.p0", opt.state[p0]["exp_avg"]); put("adamw.v.p1", opt.state[p1]["exp_avg_sq"])
g0, g1 = torch.randn(3, 4), torch.randn(5)
p0.grad, p1.grad = g0.clone(), g1.clone()
norm = torch.nn.utils.clip_grad_norm_([p0, p1], 0.5)
put("clip.g0", g0); put("clip.g1", g1); put("clip.norm", norm.reshape(1))
put("clip.g0_clipped", p0.grad); put("clip.g1_clipped", p1.grad)

# Write the safetensors container by hand (sorted names, contiguous offsets).
header, blobs, off = {"__metadata__": {"config": json.dumps(CFG), "torch": torch.__version__}}, [], 0
for name in sorted(tensors):
    a = tensors[name]
    b = a.astype("<f4").tobytes()
    header[name] = {"dtype": "F32", "shape": list(a.shape), "data_offsets": [off, off + len(b)]}
    blobs.append(b)
    off += len(b)
h = json.dumps(header, separators=(",", ":")).encode()
h += b" " * ((8 - len(h) % 8) % 8)
path = os.path.join(os.path.dirname(os.path.abspath(__file__)), "nn_golden.safetensors")
with open(path + ".tmp", "wb") as fh:
    fh.write(struct.pack("<Q", len(h)) + h + b"".join(blobs))
os.replace(path + ".tmp", path)
print(f"wrote {path}: {len(tensors)} tensors, {os.path.getsize(path)} bytes")
