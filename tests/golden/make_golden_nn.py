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
import sys

import numpy as np
import torch
import torch.nn.functional as F

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from nn_torch import UNet3d, Vae, vertex_mask  # noqa: E402

torch.manual_seed(1234)
torch.set_num_threads(1)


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
                  "heads": 2, "max_groups": 2, "zero_init_out": False,
                  "mid_attention": True},
    "refiner": {"base_channels": 2, "channel_mults": [1, 2], "num_res_blocks": 1, "attention_resolutions": [],
                "heads": 1, "max_groups": 2, "zero_init_out": False,
                "mid_attention": False},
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
