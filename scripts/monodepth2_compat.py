"""Checkpoint compatibility with the original Monodepth2 code, both ways, side by side.

The original code needs torchvision, which does not import beside this
project's PyTorch, so it runs in a second virtual environment:

    python3.11 -m venv /tmp/venv_tv && /tmp/venv_tv/bin/pip install torch==2.14.1 torchvision==0.29.1 numpy
    git clone <monodepth2> /tmp/monodepth2            # its code is read, never committed here
    python scripts/monodepth2_compat.py ours-save --out /tmp/compat
    /tmp/venv_tv/bin/python scripts/monodepth2_compat.py original \
        --monodepth2 /tmp/monodepth2 --out /tmp/compat
    python scripts/monodepth2_compat.py ours-check --out /tmp/compat

``ours-save`` writes a random-weight checkpoint from roadscale's networks;
``original`` builds the original networks with random weights, saves their
checkpoint in the official format, runs them on a fixed input, and also loads
roadscale's checkpoint into the original networks and runs that; ``ours-check``
loads the original checkpoint into roadscale and compares every output.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import torch

HEIGHT, WIDTH = 192, 640


def _input(out: Path) -> torch.Tensor:
    path = out / "input.npy"
    if not path.exists():
        rng = np.random.default_rng(0)
        np.save(path, rng.random((2, 3, HEIGHT, WIDTH), dtype=np.float32))
    return torch.from_numpy(np.load(path))


def ours_save(out: Path) -> None:
    from roadscale.networks import (
        DepthModel,
        build_depth_networks,
        new_pose_model,
        save_depth_model,
        save_pose_model,
    )

    torch.manual_seed(1)
    for arch in ("resnet18", "resnet50"):
        encoder, decoder = build_depth_networks(arch)
        for m in decoder.modules():  # the default init leaves the decoder near 0.5 everywhere
            if isinstance(m, torch.nn.Conv2d):
                torch.nn.init.normal_(m.weight, std=0.05)
        save_depth_model(out / f"ours_{arch}", DepthModel(encoder, decoder, HEIGHT, WIDTH, arch))
    save_pose_model(out / "ours_resnet18", new_pose_model(18))
    _input(out)
    print(f"roadscale checkpoints written under {out}")


def original(out: Path, code: Path) -> None:
    sys.path.insert(0, str(code))
    import torchvision.models as tvm

    for depth in (18, 50):  # the original calls resnetN(pretrained) positionally; new torchvision
        original_fn = getattr(tvm, f"resnet{depth}")  # takes weights= by keyword only
        setattr(tvm, f"resnet{depth}", lambda pretrained=False, _f=original_fn: _f(weights=None))
    import networks  # the original Monodepth2 package

    x = _input(out)
    torch.manual_seed(2)
    results = {}
    for layers in (18, 50):
        enc = networks.ResnetEncoder(layers, False).eval()
        dec = networks.DepthDecoder(enc.num_ch_enc, range(4)).eval()
        for m in dec.modules():
            if isinstance(m, torch.nn.Conv2d):
                torch.nn.init.normal_(m.weight, std=0.05)
        folder = out / f"original_resnet{layers}"
        folder.mkdir(parents=True, exist_ok=True)
        state = enc.state_dict()
        state.update(height=HEIGHT, width=WIDTH, use_stereo=False)
        torch.save(state, folder / "encoder.pth")
        torch.save(dec.state_dict(), folder / "depth.pth")
        with torch.no_grad():
            outputs = dec(enc(x))
        for s in range(4):
            results[f"original_resnet{layers}_disp{s}"] = outputs[("disp", s)].numpy()
        # The reverse: roadscale's checkpoint in the original networks.
        ours = out / f"ours_resnet{layers}"
        enc2 = networks.ResnetEncoder(layers, False).eval()
        dec2 = networks.DepthDecoder(enc2.num_ch_enc, range(4)).eval()
        state = torch.load(ours / "encoder.pth", weights_only=True)
        enc2.load_state_dict({k: v for k, v in state.items() if k in enc2.state_dict()})
        dec2.load_state_dict(torch.load(ours / "depth.pth", weights_only=True))
        with torch.no_grad():
            outputs = dec2(enc2(x))
        for s in range(4):
            results[f"ours_resnet{layers}_in_original_disp{s}"] = outputs[("disp", s)].numpy()
    pose_enc = networks.ResnetEncoder(18, False, num_input_images=2).eval()
    pose_dec = networks.PoseDecoder(pose_enc.num_ch_enc, 1, 2).eval()
    folder = out / "original_resnet18"
    torch.save(pose_enc.state_dict(), folder / "pose_encoder.pth")
    torch.save(pose_dec.state_dict(), folder / "pose.pth")
    pair = torch.cat([x[:1], x[1:]], 1)
    with torch.no_grad():
        axisangle, translation = pose_dec([pose_enc(pair)])
    results["original_pose_axisangle"] = axisangle.numpy()
    results["original_pose_translation"] = translation.numpy()
    np.savez(out / "original_outputs.npz", **results)
    print(f"original networks' checkpoints and outputs written under {out}")


def ours_check(out: Path) -> int:
    from roadscale.networks import load_depth_model, load_pose_model

    x = _input(out)
    ref = np.load(out / "original_outputs.npz")
    worst = 0.0
    rows = []
    for layers in (18, 50):
        for source, key in ((f"original_resnet{layers}", "original"), (f"ours_resnet{layers}", "ours")):
            model = load_depth_model(out / source)
            with torch.no_grad():
                outputs = model.forward(x)
            for s in range(4):
                name = f"{key}_resnet{layers}" + ("_in_original" if key == "ours" else "") + f"_disp{s}"
                diff = float(np.abs(outputs[s].numpy() - ref[name]).max())
                worst = max(worst, diff)
                rows.append((source, "original code" if key == "ours" else "roadscale", s, diff))
    pose = load_pose_model(out / "original_resnet18")
    pose.encoder.eval(), pose.decoder.eval()
    with torch.no_grad():
        axisangle, translation = pose.forward(torch.cat([x[:1], x[1:]], 1))
    for name, value in (("axisangle", axisangle), ("translation", translation)):
        diff = float(np.abs(value.numpy() - ref[f"original_pose_{name}"]).max())
        worst = max(worst, diff)
        rows.append(("original_resnet18 pose", "roadscale", name, diff))
    print("| checkpoint saved by | run by | output | max abs difference |")
    print("| --- | --- | --- | --- |")
    for source, runner, output, diff in rows:
        saver = "original code" if source.startswith("original") else "roadscale"
        print(
            f"| {saver} ({source}) | {runner} | disp scale {output} | {diff:.2e} |"
            if isinstance(output, int)
            else f"| {saver} | {runner} | pose {output} | {diff:.2e} |"
        )
    print(f"\nworst difference {worst:.2e} (target <= 1e-5): {'OK' if worst <= 1e-5 else 'FAILED'}")
    return 0 if worst <= 1e-5 else 1


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("mode", choices=["ours-save", "original", "ours-check"])
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--monodepth2", type=Path, help="folder of the original code (mode original)")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    if args.mode == "ours-save":
        ours_save(args.out)
    elif args.mode == "original":
        if args.monodepth2 is None:
            parser.error("mode original needs --monodepth2")
        original(args.out, args.monodepth2)
    else:
        sys.exit(ours_check(args.out))


if __name__ == "__main__":
    main()
