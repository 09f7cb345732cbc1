"""Benchmark RASNet on this machine: ``python -m skillgraph.policy.benchmark``.

Prints (1) batch-1 inference of a shipped checkpoint, the whole prediction (preprocessing,
network, GMM refinement), in Hz, beside an untrained ResNet-18 regressor of the same input and
output (:mod:`skillgraph.policy.resnet_baseline`) timed in the same process; (2) the fast WKV
(:func:`~skillgraph.policy.wkv.wkv_scan`) against the reference loop, forward+backward at batch 8
and forward alone at batch 1; (3) forward and forward+backward time per batch of the default
model and of ablations (each a ratio to the full model, timed in the same process), and (4) the
training time it implies for 40 demonstrations. The functions being compared are timed in turn,
round-robin, so load from other processes falls on all of them alike; the minimum over the
repeats (the least disturbed) and the median are shown. ``skillgraph bench policy`` prints (1)
and (2).

Section (1) runs every row with the policy's inference thread count (``RASNetPolicy.threads``,
1 by default, see ``skillgraph.policy.policy.INFERENCE_THREADS``); ``--threads N`` sets it, and
torch's, to N. Measured on the 2-core development machine (AMD EPYC, torch 2.13, another
process's simulations running beside it, load average 2.4-3.6), the humanoid side_grasp
checkpoint at 4x96x128, 1 thread, best of 60 calls: the network 9-9.5 ms with the inference form
of :mod:`skillgraph.policy.inference` (13-15 ms with only the module fast paths of attention.py,
spiking.py and layers.py, 23-28 ms before those), predict() 9.7-10.2 ms, i.e. 98-103 Hz on the
steadier runs (75-86 Hz on the noisiest; 55-69 Hz before the inference form), 1.2-1.53x the
ResNet-18 row (0.86-1.05x before).
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch
from rich.console import Console
from rich.table import Table

from skillgraph.policy.configuration_rasnet import RASNetConfig
from skillgraph.policy.modeling_rasnet import RASNet, count_parameters, rasnet_loss
from skillgraph.policy.policy import torch_threads
from skillgraph.policy.wkv import wkv_backend, wkv_loop, wkv_scan


def default_checkpoint() -> Path:
    """Return the checkpoint timed by default: the humanoid's side grasp (a built-in's)."""
    import skillgraph_skills

    return Path(skillgraph_skills.__file__).resolve().parent / "checkpoints" / "humanoid" \
        / "side_grasp"


def machine() -> str:
    """One line: CPU, core count, torch threads and version."""
    cpu = platform.processor() or platform.machine()
    return (f"machine: {cpu}, {os.cpu_count()} CPUs, torch {torch.__version__} with "
            f"{torch.get_num_threads()} threads")


def _time(fn: Callable[[], object], repeats: int) -> tuple[float, float]:
    fn()  # warm-up: allocations and kernel selection
    ts = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t)
    return min(ts), statistics.median(ts)


def _time_together(fns: dict[str, Callable[[], object]], repeats: dict[str, int] | int,
                   warmup: int = 1) -> dict[str, list[float]]:
    """Time each function ``repeats`` times, round-robin; seconds per call, in call order."""
    reps = repeats if isinstance(repeats, dict) else dict.fromkeys(fns, repeats)
    for fn in fns.values():
        for _ in range(warmup):
            fn()
    times: dict[str, list[float]] = {name: [] for name in fns}
    for i in range(max(reps.values())):
        for name, fn in fns.items():
            if i < reps[name]:
                t = time.perf_counter()
                fn()
                times[name].append(time.perf_counter() - t)
    return times


# ---------------------------------------------------------------------------------------- WKV
WKV_SIZES = ((48, 256, "1"), (48, 128, "2"), (48, 64, "3"), (192, 64, ""), (768, 16, ""))


def wkv_rows(repeats: int, batch: int = 8) -> list[dict]:
    """Fast WKV against the loop: fwd+bwd at ``batch`` and inference forward at batch 1 (s)."""
    rows = []
    for length, d, note in WKV_SIZES:
        g = torch.Generator().manual_seed(0)
        w, k = torch.rand(batch, length, d, generator=g), torch.randn(batch, length, d, generator=g)
        v = torch.randn(batch, length, d, generator=g).requires_grad_()
        u = torch.rand(d, generator=g)
        one = tuple(t[:1].detach() for t in (w, k, v))

        def infer(f, a=one, u=u):
            with torch.inference_mode():
                f(*a, u)

        def train(f, a=(w, k, v, u)):
            f(*a).sum().backward()

        slow = length > 200   # the loop at L=768 takes about a second per call
        loop_reps = max(1, repeats // 2) if slow else repeats
        times = _time_together(
            {"loop": lambda: train(wkv_loop), "scan": lambda: train(wkv_scan),
             "loop1": lambda: infer(wkv_loop), "scan1": lambda: infer(wkv_scan)},
            {"loop": loop_reps, "scan": 4 * repeats, "loop1": loop_reps, "scan1": 4 * repeats})
        best = {name: min(ts) for name, ts in times.items()}
        rows.append({"tokens": length, "width": d, "note": note, "batch": batch,
                     "impl": wkv_backend(),
                     "loop_s": best["loop"], "scan_s": best["scan"],
                     "loop_b1_fwd_s": best["loop1"], "scan_b1_fwd_s": best["scan1"]})
    return rows


def wkv_table(rows: list[dict]) -> Table:
    batch = rows[0]["batch"] if rows else 8
    impl = rows[0]["impl"] if rows else wkv_backend()
    table = Table(title=f"WKV, ms (minimum): fwd+bwd at batch {batch}; b=1: forward alone "
                        f"at batch 1, inference_mode; stage: the default model's; scan: "
                        f"wkv_scan ({impl}; SKILLGRAPH_WKV_EXT=0 for pure torch)")
    for col in ("L", "D", "stage", "loop", "scan", "ratio", "b=1 loop", "b=1 scan", "ratio"):
        table.add_column(col, justify="right")
    for r in rows:
        table.add_row(str(r["tokens"]), str(r["width"]), r["note"], f"{r['loop_s'] * 1e3:.2f}",
                      f"{r['scan_s'] * 1e3:.2f}", f"{r['loop_s'] / r['scan_s']:.1f}x",
                      f"{r['loop_b1_fwd_s'] * 1e3:.2f}", f"{r['scan_b1_fwd_s'] * 1e3:.3f}",
                      f"{r['loop_b1_fwd_s'] / r['scan_b1_fwd_s']:.1f}x")
    return table


def bench_wkv(repeats: int, batch: int = 8) -> Table:
    """Time the WKV (:func:`wkv_rows`) and return the table."""
    return wkv_table(wkv_rows(repeats, batch))


# ---------------------------------------------------------------------------------- inference
def _sim_frame(policy) -> tuple[np.ndarray, np.ndarray, dict[str, float]]:
    """Render the bar scene's head-camera frame (seed 0) and ground its target region.

    As the ``rasnet`` sim policy does; returns the frame, the region and the seconds each step
    took (one call each).
    """
    from skillgraph.planning import PlanningContext
    from skillgraph.policy.grounding import GroundingError, target_region
    from skillgraph.registry import load_robot
    from skillgraph.sim.world import SimWorld

    profile = load_robot(policy.robot)
    world = SimWorld(profile, "bar", 0)
    try:
        t = time.perf_counter()
        obs = world.observe()
        render = time.perf_counter() - t
        region, ground = None, float("nan")
        if policy.needs_target:
            c = policy.contract
            obj = {"side_grasp": "fanta", "lift_up": "fanta", "deliver": "hand"}.get(
                policy.skill, "tissue")       # a delivery's target is its recipient
            t = time.perf_counter()
            try:
                region = target_region(obs.rgb, obj, c.target, c.grounding, observation=obs,
                                       context=PlanningContext(robot=profile))
                ground = time.perf_counter() - t
            except GroundingError:    # then a fixed box will do for timing
                region = None
        if region is None and policy.needs_target:
            region = _centre_box(obs.rgb.shape[:2])
        return obs.rgb, region, {"render": render, "ground": ground}
    finally:
        world.close()


def _centre_box(shape: tuple[int, int]) -> np.ndarray:
    h, w = shape
    region = np.zeros((h, w), np.float32)
    region[h // 3: h // 2, 2 * w // 5: 3 * w // 5] = 1.0
    return region


def inference_rows(checkpoint: str | Path | None = None, calls: int = 200,
                   warmup: int = 20, frame: str = "sim", threads: int | None = None) -> dict:
    """Time batch-1 prediction with ``checkpoint`` and the ResNet-18 baseline, round-robin.

    Args:
        checkpoint: A RASNet checkpoint folder (default: :func:`default_checkpoint`).
        calls: Timed calls of each function.
        warmup: Untimed calls of each function first.
        frame: ``sim``: a rendered head-camera frame of the bar scene with its target grounded by
            the checkpoint's planner (as ``skillgraph run --policy rasnet`` does); ``random``:
            random pixels at the robot's camera size (640x480) and a fixed box (no simulator).
        threads: torch threads for every row (default: the policy's, ``RASNetPolicy.threads``,
            as predict() uses them).

    Returns:
        ``{"checkpoint", "frame", "input", "rows": [{"name", "what", "median_s", "min_s",
        "baseline"}], "context": {...}}``; a row's ``baseline`` names the row it is compared with.

    """
    from skillgraph.policy.checkpoint import load_checkpoint
    from skillgraph.policy.resnet_baseline import ResNet18Regressor

    checkpoint = checkpoint or default_checkpoint()
    policy = load_checkpoint(checkpoint)
    if threads is not None:
        policy.threads = threads
    cfg = policy.meta.model
    context: dict[str, float] = {}
    if frame == "sim":
        rgb, region, context = _sim_frame(policy)
    elif frame == "random":
        rgb = np.random.default_rng(0).integers(0, 256, (480, 640, 3), dtype=np.uint8)
        region = _centre_box(rgb.shape[:2]) if policy.needs_target else None
    else:
        from skillgraph.errors import UnknownNameError

        raise UnknownNameError("benchmark frame", frame, ("sim", "random"))
    regions = None if region is None else region[None]
    x = policy.preprocess(rgb[None], regions)
    torch.manual_seed(0)
    resnet = ResNet18Regressor(cfg.output_dim, in_channels=x.shape[1]).eval()
    model, gmm, mode = policy.model.eval(), policy.gmm, cfg.gmm.mode
    # a checkpoint with the state input is timed with its demonstrations' mean as the joints now
    state = (dict(zip(policy.joint_names, policy._mean.tolist(), strict=True))
             if policy.needs_state else None)
    s = None if state is None else torch.tensor([list(state.values())], dtype=torch.float32)
    a_in = policy.predict_a_in(rgb[None], regions,
                               None if s is None else s.double().numpy())[0]

    def net(m):
        with torch.inference_mode(), torch_threads(policy.threads):
            m(x, s) if m is model and s is not None else m(x)

    def resnet_path():
        with torch_threads(policy.threads), torch.inference_mode():
            resnet(policy.preprocess(rgb[None], regions)).double().numpy()

    def preprocess():
        with torch_threads(policy.threads):
            policy.preprocess(rgb[None], regions)

    h, w = rgb.shape[:2]
    shape = "x".join(map(str, x.shape[1:]))
    fns = {
        "predict": (lambda: policy.predict(rgb, target=region, state=state),
                    f"RASNet-GMM predict(), {w}x{h} frame", "resnet_path"),
        "resnet_path": (resnet_path, "ResNet-18, same preprocessing", None),
        "rasnet": (lambda: net(model), f"RASNet network, {shape}", "resnet"),
        "resnet": (lambda: net(resnet), f"ResNet-18 network, {shape}", None),
        "preprocess": (preprocess,
                       f"preprocessing, {w}x{h} -> {shape}", None),
        "gmm": (lambda: gmm.refine(a_in, mode), f"GMM refinement ({mode})", None),
    }
    times = _time_together({k: f for k, (f, _, _) in fns.items()}, calls, warmup)
    rows = [{"name": k, "what": what, "median_s": statistics.median(times[k]),
             "min_s": min(times[k]), "baseline": base} for k, (_, what, base) in fns.items()]
    return {"checkpoint": str(checkpoint), "frame": frame, "input": shape,
            "threads": policy.threads or torch.get_num_threads(),
            "params": {"rasnet": count_parameters(model), "resnet18": count_parameters(resnet)},
            "calls": calls, "rows": rows, "context": context}


def inference_table(result: dict) -> Table:
    rows = {r["name"]: r for r in result["rows"]}
    p = result["params"]
    table = Table(title=f"batch-1 inference: {Path(result['checkpoint']).name} "
                        f"({p['rasnet'] / 1e6:.2f} M params) vs ResNet-18 "
                        f"({p['resnet18'] / 1e6:.2f} M), {result['calls']} calls each, "
                        f"{result['threads']} torch thread(s)")
    for col in ("", "Hz median", "Hz best", "ms median", "ratio"):
        table.add_column(col, justify="right", no_wrap=not col)
    for r in result["rows"]:
        base = rows.get(r["baseline"]) if r["baseline"] else None
        ratio = f"{base['median_s'] / r['median_s']:.2f}x" if base else ""
        table.add_row(r["what"], f"{1 / r['median_s']:.0f}", f"{1 / r['min_s']:.0f}",
                      f"{r['median_s'] * 1e3:.2f}", ratio)
    return table


def inference_note(result: dict) -> str:
    ctx = result["context"]
    note = ("predict() = frame check, the target's region map, OpenCV resize and "
            "normalisation, the network under inference_mode and the GMM refinement; "
            "ratio: the rate relative to the ResNet-18 row below it (> 1: faster).")
    if ctx:
        note += (f" Not included: per prediction `skillgraph run --policy rasnet` also renders "
                 f"the head camera ({ctx['render'] * 1e3:.0f} ms, once here)")
        note += (f" and grounds the target with the planner ({ctx['ground'] * 1e3:.0f} ms, once "
                 "here)." if ctx["ground"] == ctx["ground"] else
                 "; the grounding failed here and a fixed box stood in.")
    return note


# -------------------------------------------------------------------------------------- model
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


def collect(*, sections: tuple[str, ...] = ("inference", "wkv"), repeats: int = 5,
            batch: int = 8, calls: int = 200, checkpoint: str | Path | None = None,
            frame: str = "sim", threads: int | None = None) -> dict:
    """Run the ``inference`` and ``wkv`` sections; JSON-ready results.

    ``threads``: torch threads of the inference rows (default: the policy's).
    """
    data: dict = {"machine": machine(), "threads": torch.get_num_threads()}
    if "inference" in sections:
        data["inference"] = inference_rows(checkpoint, calls, frame=frame, threads=threads)
    if "wkv" in sections:
        data["wkv"] = wkv_rows(repeats, batch)
    return data


def report(console: Console, *, sections: tuple[str, ...] = ("inference", "wkv", "model"),
           repeats: int = 5, batch: int = 8, calls: int = 200,
           checkpoint: str | Path | None = None, frame: str = "sim",
           threads: int | None = None) -> None:
    """Print the chosen sections (``inference``, ``wkv``, ``model``) to ``console``.

    ``threads``: torch threads of the inference rows (default: the policy's).
    """
    console.print(machine())
    if "inference" in sections:
        result = inference_rows(checkpoint, calls, frame=frame, threads=threads)
        console.print(inference_table(result))
        console.print(inference_note(result))
    if "wkv" in sections:
        console.print(bench_wkv(repeats, batch))
    if "model" in sections:
        table, fb = bench_model(repeats, batch)
        console.print(table)
        steps = -(-32 // batch)   # 40 demonstrations, 32 after the validation split
        console.print(f"training estimate, 40 demos (32 train, batch {batch}), 300 epochs: "
                      f"~{steps * fb * 300 / 60:.1f} min of forward+backward (plus validation)")


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--batch", type=int, default=8)
    p.add_argument("--calls", type=int, default=200, help="timed batch-1 inference calls")
    p.add_argument("--checkpoint", default=None, help="default: the humanoid's side grasp")
    p.add_argument("--frame", choices=("sim", "random"), default="sim")
    p.add_argument("--threads", type=int, default=None,
                   help="torch threads (default: torch's; the inference rows: the policy's, 1)")
    p.add_argument("--only", nargs="+", choices=("inference", "wkv", "model"),
                   default=("inference", "wkv", "model"))
    args = p.parse_args(argv)
    if args.threads:
        torch.set_num_threads(args.threads)
    report(Console(), sections=tuple(args.only), repeats=args.repeats, batch=args.batch,
           calls=args.calls, checkpoint=args.checkpoint, frame=args.frame,
           threads=args.threads)


if __name__ == "__main__":
    main()
