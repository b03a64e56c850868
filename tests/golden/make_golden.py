#!/usr/bin/python3
"""Writes the PyTorch golden fixtures of tests/test_golden_ops.cpp (run with Debian's python3-torch).

Each fixture is a tiny .safetensors file (written by hand below: 8-byte little-endian header length,
JSON header, raw little-endian float32) holding the inputs, the upstream gradient `gy` (a random
projection of the output, not ones), the output `y` and the gradient `grad_<name>` of every input.
Inputs are float32 values; PyTorch computes in float64 from them, so each golden is exact up to its
final rounding to float32. The op parameters go into the metadata.

    /usr/bin/python3 tests/golden/make_golden.py [out_dir]   (default: the script's folder)
"""
import json
import os
import struct
import sys

import torch
import torch.nn.functional as F


def write_safetensors(path, tensors, metadata):
    header, blobs, offset = {"__metadata__": {k: str(v) for k, v in metadata.items()}}, [], 0
    for name, t in tensors.items():
        data = t.detach().to(torch.float32).contiguous().numpy().astype("<f4").tobytes()
        header[name] = {"dtype": "F32", "shape": list(t.shape), "data_offsets": [offset, offset + len(data)]}
        blobs.append(data)
        offset += len(data)
    h = json.dumps(header, separators=(",", ":")).encode()
    h += b" " * ((8 - (8 + len(h)) % 8) % 8)  # keep the data 8-byte aligned
    tmp = path + ".tmp"
    with open(tmp, "wb") as f:
        f.write(struct.pack("<Q", len(h)) + h + b"".join(blobs))
    os.replace(tmp, path)


def leaf(gen, *shape, lo=-1.0, hi=1.0):
    """float32-representable values, held in float64 for the computation."""
    x = torch.rand(*shape, generator=gen, dtype=torch.float32) * (hi - lo) + lo
    return x.double().requires_grad_(True)


def golden(out_dir, name, inputs, fn, gen, **meta):
    y = fn(**inputs)
    gy = torch.randn(y.shape, generator=gen, dtype=torch.float32).double()
    y.backward(gy)
    tensors = dict(inputs)
    tensors["gy"] = gy
    tensors["y"] = y
    for k, v in inputs.items():
        tensors["grad_" + k] = v.grad
    meta["op"] = meta.get("op", name)
    write_safetensors(os.path.join(out_dir, name + ".safetensors"), tensors, meta)


def attention3d(q, k, v, heads):
    """Scaled dot-product attention over the D*H*W tokens; channels [h*Dh, (h+1)*Dh) are head h."""
    n, c = q.shape[:2]
    dh = c // heads
    qh, kh, vh = (t.reshape(n, heads, dh, -1) for t in (q, k, v))  # (N, heads, Dh, T)
    p = torch.softmax(torch.einsum("nhdi,nhdj->nhij", qh, kh) / dh ** 0.5, dim=-1)  # (N, heads, T, T)
    return torch.einsum("nhij,nhdj->nhdi", p, vh).reshape(q.shape)


def main():
    out_dir = sys.argv[1] if len(sys.argv) > 1 else os.path.dirname(os.path.abspath(__file__))
    gen = torch.Generator().manual_seed(20240601)

    for name, (x_shape, cout, k, stride, pad, bias) in {
        "conv3d_k1_s1_p0": ((2, 3, 4, 5, 3), 4, 1, 1, 0, True),
        "conv3d_k1_s2_p0": ((2, 3, 5, 4, 3), 4, 1, 2, 0, True),
        "conv3d_k3_s1_p1": ((2, 3, 5, 4, 3), 4, 3, 1, 1, True),
        "conv3d_k3_s1_p0": ((1, 2, 5, 5, 4), 3, 3, 1, 0, True),
        "conv3d_k3_s2_p1": ((2, 3, 5, 6, 3), 4, 3, 2, 1, False),
    }.items():
        inputs = {"x": leaf(gen, *x_shape), "weight": leaf(gen, cout, x_shape[1], k, k, k, lo=-0.5, hi=0.5)}
        if bias:
            inputs["bias"] = leaf(gen, cout)
        golden(out_dir, name, inputs,
               lambda x, weight, bias=None: F.conv3d(x, weight, bias, stride=stride, padding=pad),
               gen, op="conv3d", stride=stride, padding=pad)

    for name, silu in (("group_norm", False), ("group_norm_silu", True)):
        inputs = {"x": leaf(gen, 2, 6, 3, 5, 3, lo=-2, hi=3), "gamma": leaf(gen, 6, lo=0.5, hi=1.5),
                  "beta": leaf(gen, 6)}
        golden(out_dir, name, inputs,
               lambda x, gamma, beta: (F.silu if silu else (lambda t: t))(F.group_norm(x, 3, gamma, beta, 1e-5)),
               gen, groups=3, eps=1e-5)

    for name, shape, heads in (("attention_1head", (2, 4, 3, 2, 3), 1), ("attention_3heads", (1, 6, 2, 3, 2), 3)):
        inputs = {"q": leaf(gen, *shape, lo=-2, hi=2), "k": leaf(gen, *shape, lo=-2, hi=2), "v": leaf(gen, *shape)}
        golden(out_dir, name, inputs, lambda q, k, v: attention3d(q, k, v, heads), gen, op="attention3d", heads=heads)

    golden(out_dir, "upsample_nearest2x", {"x": leaf(gen, 2, 3, 2, 3, 2)},
           lambda x: F.interpolate(x, scale_factor=2, mode="nearest"), gen)
    golden(out_dir, "avg_pool2x", {"x": leaf(gen, 2, 3, 4, 2, 6)}, lambda x: F.avg_pool3d(x, 2), gen)

    # The ResBlock chain: x + conv3d(silu(group_norm(x)))
    inputs = {"x": leaf(gen, 2, 6, 4, 3, 5), "gamma": leaf(gen, 6, lo=0.5, hi=1.5), "beta": leaf(gen, 6),
              "weight": leaf(gen, 6, 6, 3, 3, 3, lo=-0.3, hi=0.3), "bias": leaf(gen, 6)}
    golden(out_dir, "chain_gn_silu_conv_residual", inputs,
           lambda x, gamma, beta, weight, bias: x + F.conv3d(F.silu(F.group_norm(x, 3, gamma, beta, 1e-5)), weight,
                                                             bias, padding=1),
           gen, op="chain", groups=3, eps=1e-5, stride=1, padding=1)
    print("torch", torch.__version__, "wrote fixtures to", out_dir)


if __name__ == "__main__":
    main()
