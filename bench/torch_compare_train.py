#!/usr/bin/python3
"""PyTorch side of `genudc bench train`: one training step of a stage of the same architecture
(tests/golden/nn_torch.py, the twins of nn/) with the same batch, optimiser (AdamW, clipping) and,
for the diffusion, EMA. Prints one JSON line: median seconds per step after one warm-up step and the
peak resident memory of this process.

PyTorch runs in the informed configuration of bench/torch_setup.py (OpenBLAS-OpenMP,
torch.set_num_threads, the glibc allocator variables; re-executed with them when missing), named in
the JSON line ("setup"). Run by the benchmark with OMP_NUM_THREADS:
  torch_compare_train.py --config configs/tiny-32.json --measure vae --batch 4 --repeats 3 --threads 2
"""
import argparse
import json
import os
import resource
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
sys.path.insert(0, os.path.join(HERE, "..", "tests", "golden"))
import torch_setup  # noqa: E402

torch_setup.ensure_env()
import torch  # noqa: E402
import nn_torch  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--config", required=True)
    ap.add_argument("--measure", required=True, choices=["vae", "diffusion", "refiner"])
    ap.add_argument("--batch", type=int, required=True)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--threads", type=int, default=2)
    a = ap.parse_args()
    torch.set_num_threads(a.threads)
    torch.manual_seed(1)
    run = json.load(open(a.config))
    cfg = nn_torch.fill_defaults(run.get("model", {}))
    st = {"lr": 1e-4, "weight_decay": 0.0, "grad_clip": 1.0, **run.get("train", {}).get(a.measure, {})}
    X, B = cfg["resolution"], a.batch
    cin = 6 if cfg["joint_fv"] else 3

    if a.measure == "vae":
        model = nn_torch.build_vae(cfg)
        f = (torch.rand(B, cin, X, X, X) < 0.05).float() * 2 - 1
        loss_fn = lambda: nn_torch.vae_loss(model, f, cfg)
    elif a.measure == "diffusion":
        model = nn_torch.build_diffusion(cfg)
        r, c = nn_torch.latent_resolution(cfg), cfg["vae"]["latent_channels"]
        betas = torch.linspace(1e-4, 0.02, 1000, dtype=torch.float64)
        abar = torch.cumprod(1 - betas, 0).float()
        z0 = torch.rand(B, c, r, r, r) * 2 - 1

        def loss_fn():
            t = torch.randint(0, 1000, (B,))
            eps = torch.randn_like(z0)
            ab = abar[t].view(B, 1, 1, 1, 1)
            xt = ab.sqrt() * z0 + (1 - ab).sqrt() * eps
            return torch.nn.functional.l1_loss(model(xt, t.float()), eps)
    else:
        model = nn_torch.build_refiner(cfg)
        f = (torch.rand(B, 3, X, X, X) < 0.05).float() * 2 - 1
        v = torch.rand(B, 3, X, X, X) * 2 - 1
        mask = torch.from_numpy(nn_torch.vertex_mask(f.numpy()))
        loss_fn = lambda: nn_torch.refiner_loss(model(f), v, mask)

    model.train()
    opt = torch.optim.AdamW(model.parameters(), lr=st["lr"], weight_decay=st["weight_decay"])
    ema = [p.detach().clone() for p in model.parameters()] if a.measure == "diffusion" else None
    decay = run.get("ddpm", {}).get("ema_decay", 0.999)

    def step():
        opt.zero_grad(set_to_none=True)
        loss = loss_fn()
        loss.backward()
        torch.nn.utils.clip_grad_norm_(model.parameters(), st["grad_clip"] if st["grad_clip"] > 0 else float("inf"))
        opt.step()
        if ema is not None:
            with torch.no_grad():
                for s, p in zip(ema, model.parameters()):
                    s.mul_(decay).add_(p.detach(), alpha=1 - decay)
        return float(loss)

    step()  # warm-up
    times, loss = [], 0.0
    for _ in range(a.repeats):
        t0 = time.perf_counter()
        loss = step()
        times.append(time.perf_counter() - t0)
    times.sort()
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    print(json.dumps({"stage": a.measure, "batch": B, "sec_per_step": times[len(times) // 2], "peak_rss_mb": peak_mb,
                      "params": sum(p.numel() for p in model.parameters()), "loss": loss,
                      "threads": torch.get_num_threads(), "torch": torch.__version__,
                      "setup": torch_setup.describe(torch)}))


if __name__ == "__main__":
    main()
