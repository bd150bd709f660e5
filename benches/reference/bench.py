"""Times the PyTorch reference against benches/model.rs's two items, on the CPU.

(a) one stage-2 iteration (1 D step + 2 G/C steps, window sampling included) at
    batch 32, T = 32, after one stage-1 iteration, as `stage2/stage2_iteration_b32_t32`;
(b) one 64-frame clip at batch 1 from a fresh generator (eval mode, no autograd, path
    bounded to [-1, 1], mix 0.5/0.5 of classes 0 and 3, a new seed each call), as
    `sample_64_frames_b1`.

Prints one JSON object on stdout; progress goes to stderr.

    python bench.py --threads 2 [--lstm torch,fused] [--iters 20] [--samples 300]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time

import torch

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import motion_gan as mg  # noqa: E402


def _median_time(fn, warmup: int, n: int) -> tuple[float, list[float]]:
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), times


def bench_impl(impl: str, args) -> dict:
    cfg, tcfg = mg.ModelConfig(), mg.TrainConfig()
    data = mg.hdm05_shaped_set(cfg.classes, cfg.pose_dim)

    torch.manual_seed(0)
    nets = mg.Networks(cfg, impl)
    trainer = mg.Trainer(cfg, tcfg, nets)
    gen = torch.Generator().manual_seed(0)
    trainer.stage1_iteration(data, gen)
    print(f"[{impl}] stage-2 iteration: {args.warmup} warm-up + {args.iters}", file=sys.stderr)
    s2, s2_all = _median_time(
        lambda: trainer.stage2_iteration(data, gen), args.warmup, args.iters
    )

    # A fresh generator for sampling, as the Rust bench makes a new Trainer for it.
    torch.manual_seed(1)
    sampler = mg.Sampler(mg.Generator(cfg, impl), data.norm_mean, data.norm_std)
    mix = [0.0] * cfg.classes
    mix[0] = mix[3] = 0.5
    seed = [0]

    def one_sample():
        seed[0] += 1
        return sampler.sample(mix, 64, seed[0])

    print(f"[{impl}] 64-frame sample: 20 warm-up + {args.samples}", file=sys.stderr)
    smp, smp_all = _median_time(one_sample, 20, args.samples)
    return {
        "stage2_iteration_s": s2,
        "stage2_iteration_min_s": min(s2_all),
        "sample_64_b1_s": smp,
        "sample_64_b1_min_s": min(smp_all),
        "stage2_iters": args.iters,
        "samples": args.samples,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, default=2, help="torch.set_num_threads (2)")
    ap.add_argument(
        "--lstm",
        default="torch,fused",
        help="comma list of LSTM implementations: torch (torch.nn.LSTM), fused "
        "(hand-rolled cell, the Rust layer's structure); the first is the headline",
    )
    ap.add_argument("--iters", type=int, default=20, help="timed stage-2 iterations")
    ap.add_argument("--warmup", type=int, default=3, help="warm-up stage-2 iterations")
    ap.add_argument("--samples", type=int, default=300, help="timed 64-frame samples")
    args = ap.parse_args()

    torch.set_num_threads(args.threads)
    cfg = mg.ModelConfig()
    impls = [s.strip() for s in args.lstm.split(",") if s.strip()]
    results = {impl: bench_impl(impl, args) for impl in impls}
    head = results[impls[0]]
    flops = mg.generation_flops(cfg, frames=64, batch=1)
    nets = mg.Networks(cfg, impls[0])
    out = {
        "stage2_iteration_s": head["stage2_iteration_s"],
        "sample_64_b1_s": head["sample_64_b1_s"],
        "headline_lstm": impls[0],
        "by_lstm": results,
        "threads": torch.get_num_threads(),
        "torch_version": torch.__version__,
        "python": sys.version.split()[0],
        "loadavg_1m_at_end": os.getloadavg()[0],
        "cpu_count": os.cpu_count(),
        "generation_64_flops": flops,
        "sample_64_b1_gflops_per_s": flops["matmul_total"] / head["sample_64_b1_s"] / 1e9,
        "param_counts": mg.torch_param_counts(nets),
        "param_counts_rust_by_hand": mg.rust_param_counts(cfg),
    }
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
