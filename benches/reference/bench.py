"""Times the PyTorch reference against benches/model.rs's items, on the CPU.

(a) `stage2`: one stage-2 iteration (1 D step + 2 G/C steps, window sampling
    included) at batch 32, T = 32, after one stage-1 iteration, as
    `stage2/stage2_iteration_b32_t32` (the old configuration: D = 57, the paper's
    position decoder, windows only) -> `stage2_iteration_s`;
(b) `sample`: one 64-frame clip at batch 1 from a fresh generator (eval mode, no
    autograd, path bounded to [-1, 1], mix 0.5/0.5 of classes 0 and 3, a new seed each
    call), as `sample_64_frames_b1` (old configuration) -> `sample_64_b1_s`;
(c) `stage2_shipped`: the shipped model's stage-2 iteration (assets/hdm05.ckpt's
    header: D = 51, the rotation decoder and its FK, latent leak, a 96-frame rollout
    cut to 32-frame windows, the acceleration term) at batch 32 on synthetic 51-D
    clips, after one stage-1 iteration of the rotation decoder, as
    `stage2/stage2_iteration_b32_shipped_hdm05` (HDM05's own clips there)
    -> `stage2_shipped_s`;
(d) `sample_at_30fps`: a 64-frame clip at 30 fps from the shipped 15 fps model at
    batch 1 (33 model frames, leak, low-pass, the cubic, decoder + FK on the 64
    frames, output_rotations, travel rescaled), as `sample_64_frames_at_30fps_b1`
    -> `sample_64_at_30fps_b1_s`; `sample_64_at_30fps_b1_with_span_decode_s` also
    decodes the 33 model frames, which Rust's sample_at did and threw away until
    session 19.

Prints one JSON object on stdout; progress goes to stderr.

    python bench.py --threads 2 [--lstm torch,fused] [--iters 20] [--samples 300]
        [--items stage2,sample,stage2_shipped,sample_at_30fps]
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


ITEMS = ("stage2", "sample", "stage2_shipped", "sample_at_30fps")


def _mix(classes: int) -> list[float]:
    mix = [0.0] * classes
    mix[0] = mix[3] = 0.5
    return mix


def _time_stage2(cfg, tcfg, data, impl: str, fk, label: str, args):
    """Fresh networks (seed 0), one stage-1 iteration, then the stage-2 iteration
    timed: (median, every time)."""
    torch.manual_seed(0)
    trainer = mg.Trainer(cfg, tcfg, mg.Networks(cfg, impl, fk))
    gen = torch.Generator().manual_seed(0)
    trainer.stage1_iteration(data, gen)
    print(f"[{impl}] {label}: {args.warmup} warm-up + {args.iters}", file=sys.stderr)
    return _median_time(lambda: trainer.stage2_iteration(data, gen), args.warmup, args.iters)


def bench_impl(impl: str, args) -> dict:
    cfg, tcfg = mg.ModelConfig(), mg.TrainConfig()
    data = mg.hdm05_shaped_set(cfg.classes, cfg.pose_dim)
    out = {}

    if "stage2" in args.items:
        s2, s2_all = _time_stage2(cfg, tcfg, data, impl, None, "stage-2 iteration", args)
        out.update(stage2_iteration_s=s2, stage2_iteration_min_s=min(s2_all))

    if "sample" in args.items:
        # A fresh generator for sampling, as the Rust bench makes a new Trainer for it.
        torch.manual_seed(1)
        sampler = mg.Sampler(mg.Generator(cfg, impl), data.norm_mean, data.norm_std)
        mix = _mix(cfg.classes)
        seed = [0]

        def one_sample():
            seed[0] += 1
            return sampler.sample(mix, 64, seed[0])

        print(f"[{impl}] 64-frame sample: 20 warm-up + {args.samples}", file=sys.stderr)
        smp, smp_all = _median_time(one_sample, 20, args.samples)
        out.update(sample_64_b1_s=smp, sample_64_b1_min_s=min(smp_all))

    if "stage2_shipped" in args.items or "sample_at_30fps" in args.items:
        header = mg.read_checkpoint_header(args.checkpoint)
        scfg, stcfg = mg.shipped_configs(header)
        fk = mg.PoseFK.from_header(header)

    if "stage2_shipped" in args.items:
        sdata = mg.hdm05_shaped_set(scfg.classes, scfg.pose_dim)
        label = f"shipped stage-2 iteration (rollout {stcfg.rollout}, window {stcfg.window})"
        s2s, s2s_all = _time_stage2(scfg, stcfg, sdata, impl, fk, label, args)
        out.update(stage2_shipped_s=s2s, stage2_shipped_min_s=min(s2s_all))

    if "sample_at_30fps" in args.items:
        torch.manual_seed(1)
        sampler = mg.Sampler(
            mg.Generator(scfg, impl, fk), fk.pos_mean, fk.pos_std, fps=header["data"]["fps"]
        )
        mix = _mix(scfg.classes)
        seed = [0]

        def one_clip(decode_span=False):
            seed[0] += 1
            return sampler.sample_at(mix, 64, 30.0, seed[0], decode_span=decode_span)

        print(f"[{impl}] 64 frames at 30 fps: 20 warm-up + {args.samples}", file=sys.stderr)
        at30, at30_all = _median_time(one_clip, 20, args.samples)
        span, span_all = _median_time(lambda: one_clip(True), 20, args.samples)
        out.update(
            sample_64_at_30fps_b1_s=at30,
            sample_64_at_30fps_b1_min_s=min(at30_all),
            sample_64_at_30fps_b1_with_span_decode_s=span,
            sample_64_at_30fps_b1_with_span_decode_min_s=min(span_all),
            sample_64_at_30fps_span=sampler.span(64, 30.0),
        )
    out.update(stage2_iters=args.iters, samples=args.samples)
    return out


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
    ap.add_argument(
        "--items",
        default=",".join(ITEMS),
        help="comma list of the items to time (default all): " + ", ".join(ITEMS),
    )
    ap.add_argument(
        "--checkpoint",
        default=mg.shipped_checkpoint(),
        help="the checkpoint whose header sets the shipped items (assets/hdm05.ckpt)",
    )
    args = ap.parse_args()
    args.items = [s.strip() for s in args.items.split(",") if s.strip()]
    unknown = [s for s in args.items if s not in ITEMS]
    if unknown:
        ap.error(f"unknown items {unknown}; the items are {', '.join(ITEMS)}")

    torch.set_num_threads(args.threads)
    cfg = mg.ModelConfig()
    impls = [s.strip() for s in args.lstm.split(",") if s.strip()]
    results = {impl: bench_impl(impl, args) for impl in impls}
    head = results[impls[0]]
    flops = mg.generation_flops(cfg, frames=64, batch=1)
    nets = mg.Networks(cfg, impls[0])
    headline = (
        "stage2_iteration_s",
        "sample_64_b1_s",
        "stage2_shipped_s",
        "sample_64_at_30fps_b1_s",
        "sample_64_at_30fps_b1_with_span_decode_s",
    )
    out = {key: head[key] for key in headline if key in head}
    out.update({
        "items": args.items,
        "headline_lstm": impls[0],
        "by_lstm": results,
        "threads": torch.get_num_threads(),
        "torch_version": torch.__version__,
        "python": sys.version.split()[0],
        "loadavg_1m_at_end": os.getloadavg()[0],
        "cpu_count": os.cpu_count(),
        "generation_64_flops": flops,
        "param_counts": mg.torch_param_counts(nets),
        "param_counts_rust_by_hand": mg.rust_param_counts(cfg),
    })
    if "sample_64_b1_s" in head:
        out["sample_64_b1_gflops_per_s"] = flops["matmul_total"] / head["sample_64_b1_s"] / 1e9
    if "stage2_shipped" in args.items or "sample_at_30fps" in args.items:
        header = mg.read_checkpoint_header(args.checkpoint)
        scfg, _ = mg.shipped_configs(header)
        fk = mg.PoseFK.from_header(header)
        sampler = mg.Sampler(mg.Generator(scfg, impls[0], fk), fk.pos_mean, fk.pos_std,
                             fps=header["data"]["fps"])
        span = sampler.span(64, 30.0)
        shipped_flops = mg.generation_flops(scfg, frames=span, batch=1, decoded=64)
        out["generation_64_at_30fps_flops"] = shipped_flops
        out["param_counts_shipped"] = mg.torch_param_counts(mg.Networks(scfg, impls[0], fk))
        out["param_counts_shipped_rust_by_hand"] = mg.rust_param_counts(scfg)
        if "sample_64_at_30fps_b1_s" in head:
            out["sample_64_at_30fps_b1_gflops_per_s"] = (
                shipped_flops["matmul_total"] / head["sample_64_at_30fps_b1_s"] / 1e9
            )
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
