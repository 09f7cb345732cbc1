"""Benchmark RASNet on this machine: ``python -m skillgraph.policy.benchmark``.

Prints (1) the fast WKV scan against the reference loop, (2) forward and forward+backward time
per batch of the default model and of ablations (each a ratio to the full model, timed in the same
process), and (3) the training time it implies for 40 demonstrations. Times are the minimum over
the repeats (the least disturbed by other load); the median is shown beside it.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import time
from collections.abc import Callable

import torch
from rich.console import Console
from rich.table import Table

from skillgraph.policy.configuration_rasnet import RASNetConfig
from skillgraph.policy.modeling_rasnet import RASNet, count_parameters, rasnet_loss
from skillgraph.policy.wkv import wkv_loop, wkv_scan


def _time(fn: Callable[[], object], repeats: int) -> tuple[float, float]:
    fn()  # warm-up: allocations and kernel selection
    ts = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t)
    return min(ts), statistics.median(ts)


def bench_wkv(repeats: int, batch: int = 8) -> Table:
    table = Table(title=f"WKV, forward+backward, batch {batch} (ms)")
    for col in ("tokens L", "width D", "loop", "scan", "loop / scan"):
        table.add_column(col, justify="right")
    for length in (48, 192, 768):
        d = 12288 // length   # C*H*W of stage 1 at the default size, tokenised differently
        w, k = torch.rand(batch, length, d), torch.randn(batch, length, d)
        v, u = torch.randn(batch, length, d, requires_grad=True), torch.rand(d)
        args = (w, k, v, u)
        loop, _ = _time(lambda a=args: wkv_loop(*a).sum().backward(), max(1, repeats // 2))
        scan, _ = _time(lambda a=args: wkv_scan(*a).sum().backward(), repeats)
        table.add_row(str(length), str(d), f"{loop * 1e3:.1f}", f"{scan * 1e3:.1f}",
                      f"{loop / scan:.1f}x")
    return table


def bench_model(repeats: int, batch: int) -> tuple[Table, float]:
    base = RASNetConfig()
    variants = {"full (default)": {}, "no GSM": {"use_gsm": False},
                "no spiking branch": {"use_spiking_branch": False},
                "no spike neuron": {"use_spike_neuron": False}, "no WKV": {"use_wkv": False},
                "bidirectional scan": {"scan": "bidirectional"}}
    table = Table(title=f"RASNet at {base.image_width}x{base.image_height}, CPU, "
                        f"{torch.get_num_threads()} threads")
    for col in ("variant", "params", "MB", "fwd b=1 ms", f"fwd+bwd b={batch} ms (median)",
                "ratio"):
        table.add_column(col, justify="right")
    full_fb = 0.0
    for name, change in variants.items():
        torch.manual_seed(0)
        cfg = RASNetConfig.model_validate({**base.model_dump(), **change})
        model = RASNet(cfg)
        x1 = torch.randn(1, 3, cfg.image_height, cfg.image_width)
        xb = torch.randn(batch, 3, cfg.image_height, cfg.image_width)
        yb = torch.randn(batch, cfg.output_dim)

        def fwd(model=model, x1=x1):
            with torch.inference_mode():
                model.eval()(x1)

        def fwd_bwd(model=model, xb=xb, yb=yb):
            model.train()
            model.zero_grad(set_to_none=True)
            rasnet_loss(model(xb), yb).backward()

        f, _ = _time(fwd, repeats)
        fb, fb_med = _time(fwd_bwd, repeats)
        full_fb = full_fb or fb
        size = sum(t.numel() * t.element_size() for t in model.state_dict().values()) / 1e6
        table.add_row(name, f"{count_parameters(model):,}", f"{size:.2f}", f"{f * 1e3:.0f}",
                      f"{fb * 1e3:.0f} ({fb_med * 1e3:.0f})", f"{fb / full_fb:.2f}")
    return table, full_fb


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--batch", type=int, default=8)
    args = p.parse_args(argv)
    console = Console()
    console.print(f"machine: {platform.processor() or platform.machine()}, "
                  f"torch {torch.__version__}")
    console.print(bench_wkv(args.repeats, args.batch))
    table, fb = bench_model(args.repeats, args.batch)
    console.print(table)
    steps = -(-32 // args.batch)   # 40 demonstrations, 32 after the validation split
    console.print(f"training estimate, 40 demos (32 train, batch {args.batch}), 300 epochs: "
                  f"~{steps * fb * 300 / 60:.1f} min of forward+backward (plus validation)")


if __name__ == "__main__":
    main()
