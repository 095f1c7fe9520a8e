"""The Monodepth2 monocular recipe, readable in one place.

Frames {0, -1, +1}; a depth network on frame 0 and a separate pose ResNet on
each (source, target) pair; for every decoder scale the disparity is upsampled
to full resolution, turned into depth by disp_to_depth(0.1, 100), and the
sources are warped into the target; the loss is the per-pixel minimum
reprojection error (0.85 SSIM + 0.15 L1), auto-masked by the identity
reprojection, plus 1e-3 edge-aware smoothness on the mean-normalised disparity
divided by 2^scale, averaged over scales. Adam 1e-4 with a step decay. Runs in
one process, or under ``torchrun`` with DistributedDataParallel (gloo on CPU,
nccl on GPU).
"""

from __future__ import annotations

import csv
import json
import math
import os
import shutil
import time
from pathlib import Path

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F
from torch.utils.data import DataLoader
from torch.utils.data.distributed import DistributedSampler
from tqdm import tqdm

from ..camera import Framing
from ..geometry.disparity import disp_to_depth
from ..io import atomic_open, write_json
from ..kitti import KittiFrames, read_split_file
from ..metrics import evaluate_scaled, evaluation_mask, median_scale, resize_prediction
from ..networks import (
    DepthModel,
    build_depth_networks,
    load_depth_model,
    load_pose_model,
    new_pose_model,
    save_depth_model,
    save_pose_model,
)
from ..networks.checkpoint import check_state_dict, load_state_dict_file
from ..networks.models import PoseModel
from .config import TrainConfig
from .data import MonoDataset, drive_camera
from .geometry import transformation_from_parameters, warp
from .losses import min_reprojection_with_automask, road_plane_loss, smoothness_loss

# TensorBoard (optional extras) imported where used: a plain install runs without it.

__all__ = ["MonoDepthSystem", "Trainer", "compute_losses"]


class MonoDepthSystem(nn.Module):
    """Depth encoder + decoder and pose encoder + decoder as one module (one DDP wrapper)."""

    def __init__(self, arch: str, pose_layers: int = 18, pose_init_forward: float = 0.0):
        super().__init__()
        self.depth_encoder, self.depth_decoder = build_depth_networks(arch)
        pose = new_pose_model(pose_layers)
        self.pose_encoder, self.pose_decoder = pose.encoder, pose.decoder
        self.freeze_classifiers()
        if pose_init_forward:
            # Output channels per frame: axis-angle (3) then translation (3); pairs are ordered earlier ->
            # later, so forward motion is -Z for every pair. The decoder scales its output by 0.01.
            last = self.pose_decoder.net[3]
            with torch.no_grad():
                for frame in range(last.bias.shape[0] // 6):
                    last.bias[6 * frame + 5] = -pose_init_forward / 0.01

    def freeze_classifiers(self) -> None:
        """The ResNets' ImageNet classifiers (fc) are kept for the checkpoint format but never used:
        frozen, so that DDP does not wait for their gradients."""
        for encoder in (self.depth_encoder, self.pose_encoder):
            fc = getattr(getattr(encoder, "encoder", None), "fc", None)
            if fc is not None:
                fc.requires_grad_(False)

    def forward(self, inputs: dict, frame_ids=(0, -1, 1)):
        disparities = self.depth_decoder(self.depth_encoder(inputs[("color_aug", 0, 0)]))
        poses = {}
        for f in frame_ids[1:]:
            pair = [inputs[("color_aug", f, 0)], inputs[("color_aug", 0, 0)]]
            if f > 0:
                pair = pair[::-1]
            axisangle, translation = self.pose_decoder([self.pose_encoder(torch.cat(pair, 1))])
            poses[f] = transformation_from_parameters(axisangle[:, 0], translation[:, 0], invert=f < 0)
        return disparities, poses


def compute_losses(inputs: dict, disparities: dict, poses: dict, config: TrainConfig) -> dict:
    """The recipe's loss for one batch; returns {"loss": total, ("loss", s): per scale}."""
    target = inputs[("color", 0, 0)]
    h, w = target.shape[-2:]
    sources = [f for f in poses]
    losses = {}
    total = 0.0
    for s in config.scales:
        disp = F.interpolate(disparities[s], (h, w), mode="bilinear", align_corners=False)
        _, depth = disp_to_depth(disp, config.min_depth, config.max_depth)
        if s == 0 and config.road_weight:
            losses["road"] = road_plane_loss(
                depth, inputs[("inv_K", 0)], inputs[("road", 0)], inputs["road_normal"], config.road_offset
            )
        warped = [
            warp(inputs[("color", f, 0)], depth, inputs[("K", 0)], inputs[("inv_K", 0)], poses[f])
            for f in sources
        ]
        identity = [inputs[("color", f, 0)] for f in sources] if config.automask else None
        reprojection, _ = min_reprojection_with_automask(target, warped, identity, config.ssim_weight)
        smooth = smoothness_loss(disparities[s], inputs[("color", 0, s)])
        losses[("loss", s)] = reprojection + config.disparity_smoothness * smooth / (2**s)
        total = total + losses[("loss", s)]
    losses["loss"] = total / len(config.scales)
    if config.road_weight:
        losses["loss"] = losses["loss"] + config.road_weight * losses["road"]
    return losses


def _distributed() -> tuple[int, int, int]:
    world = int(os.environ.get("WORLD_SIZE", "1"))
    return int(os.environ.get("RANK", "0")), world, int(os.environ.get("LOCAL_RANK", "0"))


def _bar_fields(losses: dict) -> dict:
    """The progress bar's losses; with the road term, the batch's road scale spread about the drive's
    median as a percentage (exp of the term's root mean square, the log ratio's)."""
    fields = {k: f"{v:.4f}" for k, v in losses.items()}
    if "road" in losses:
        fields["road scale spread"] = f"{100 * math.expm1(math.sqrt(max(0.0, losses['road']))):.1f}%"
    return fields


class Trainer:
    """Train a depth network (from scratch) with the recipe; checkpoints in Monodepth2's folder layout.

    ``out/models/weights_<epoch>/`` holds encoder.pth (with height, width), depth.pth,
    pose_encoder.pth, pose.pth, adam.pth and trainer_state.json; ``out/models/latest.json``
    names the newest. ``out/log.csv`` has the loss, learning rate and validation Abs Rel.
    """

    def __init__(self, config: TrainConfig, resume: bool = False):
        self.config = config.validate()
        self.rank, self.world_size, local_rank = _distributed()
        use_cuda = config.device == "cuda" or (config.device == "auto" and torch.cuda.is_available())
        self.device = torch.device(f"cuda:{local_rank}" if use_cuda else "cpu")
        if self.world_size > 1 and not torch.distributed.is_initialized():
            torch.distributed.init_process_group("nccl" if use_cuda else "gloo")
        torch.manual_seed(config.seed)
        self.out = Path(config.out)
        system = MonoDepthSystem(config.arch, config.pose_layers, config.pose_init_forward)
        if config.init_depth:
            # Any training size: the networks are convolutional (Monodepth2 fine-tunes 640x192 at 1024x320).
            start = load_depth_model(config.init_depth, arch=config.arch)
            system.depth_encoder.load_state_dict(start.encoder.state_dict())
            system.depth_decoder.load_state_dict(start.decoder.state_dict())
        if config.init_pose:  # the release's own pose network (its ResNet depth, whatever pose_layers says)
            pose = load_pose_model(config.init_pose)
            system.pose_encoder, system.pose_decoder = pose.encoder.train(), pose.decoder.train()
            system.freeze_classifiers()
        self.system = system.to(self.device)
        self.model = self.system
        if self.world_size > 1:
            self.model = nn.parallel.DistributedDataParallel(
                self.system, device_ids=[local_rank] if use_cuda else None
            )
        self.optimizer = torch.optim.Adam(self.system.parameters(), config.learning_rate)
        self.scheduler = torch.optim.lr_scheduler.StepLR(
            self.optimizer, config.scheduler_step_size, config.scheduler_gamma
        )
        entries = read_split_file(config.split)
        self.dataset = MonoDataset(
            entries,
            config.data_path,
            config.height,
            config.width,
            config.scales,
            augment=config.augment,
            cache=config.cache_images,
            seed=config.seed,
            framing=config.framing,
            camera_height=config.camera_height,
            road=bool(config.road_weight),
        )
        if config.val_split:
            # Checked now, not after the first epoch's hours: every validation line needs its image.
            val = KittiFrames(read_split_file(config.val_split), raw_root=config.data_path)
            for i in range(len(val)):
                val.image_path(i)
        self.sampler = (
            DistributedSampler(self.dataset, self.world_size, self.rank, shuffle=True, seed=config.seed)
            if self.world_size > 1
            else None
        )
        self.step = 0
        self.epoch = 0
        if resume:
            self._resume()

    # ---- checkpoints ----------------------------------------------------------------------

    def _folder(self, epoch: int) -> Path:
        return self.out / "models" / f"weights_{epoch}"

    def depth_model(self) -> DepthModel:
        c = self.config
        return DepthModel(self.system.depth_encoder, self.system.depth_decoder, c.height, c.width, c.arch)

    def save(self) -> Path:
        folder = self._folder(self.epoch)
        save_depth_model(folder, self.depth_model())

        save_pose_model(folder, PoseModel(self.system.pose_encoder, self.system.pose_decoder))
        with atomic_open(folder / "adam.pth", "wb") as f:
            torch.save(
                {"optimizer": self.optimizer.state_dict(), "scheduler": self.scheduler.state_dict()}, f
            )
        write_json(
            folder / "trainer_state.json",
            {
                "epoch": self.epoch,
                "step": self.step,
                "lr": self.optimizer.param_groups[0]["lr"],
                "config": self.config.as_dict(),
            },
        )
        write_json(self.out / "models" / "latest.json", {"folder": folder.name, "epoch": self.epoch})
        if self.config.keep_last_only:  # only this run's own checkpoint folders, older than the new one
            for older in (self.out / "models").glob("weights_*"):
                if older != folder and older.is_dir():
                    shutil.rmtree(older)
        return folder

    def _resume(self) -> None:
        latest = self.out / "models" / "latest.json"
        if not latest.is_file():
            return
        folder = self.out / "models" / json.loads(latest.read_text())["folder"]
        s = self.system
        for module, name in (
            (s.depth_encoder, "encoder.pth"),
            (s.depth_decoder, "depth.pth"),
            (s.pose_encoder, "pose_encoder.pth"),
            (s.pose_decoder, "pose.pth"),
        ):
            state = load_state_dict_file(folder / name)
            module.load_state_dict(check_state_dict(state, module, folder / name), strict=False)
        opt = torch.load(folder / "adam.pth", map_location=self.device, weights_only=True)
        self.optimizer.load_state_dict(opt["optimizer"])
        self.scheduler.load_state_dict(opt["scheduler"])
        state = json.loads((folder / "trainer_state.json").read_text())
        self.epoch, self.step = int(state["epoch"]), int(state["step"])
        # The config wins over the saved schedule, so a run can be resumed with a later decay;
        # the learning rate is then where that schedule puts it at this epoch.
        c = self.config
        self.scheduler.step_size, self.scheduler.gamma = c.scheduler_step_size, c.scheduler_gamma
        lr = c.learning_rate * c.scheduler_gamma ** (self.epoch // c.scheduler_step_size)
        self.scheduler.base_lrs = [c.learning_rate for _ in self.optimizer.param_groups]
        for group in self.optimizer.param_groups:
            group["lr"] = group["initial_lr"] = lr

    # ---- validation -----------------------------------------------------------------------

    @torch.no_grad()
    def validate(self) -> float:
        """Mean per-frame GT-median Abs Rel on the validation split (NaN without one)."""
        if not self.config.val_split:
            return math.nan
        frames = KittiFrames(read_split_file(self.config.val_split), raw_root=self.config.data_path)
        model = self.depth_model()
        self.system.eval()
        errors = []
        views: dict = {}  # one framing per drive, as in training
        for i in range(len(frames)):
            gt, _ = frames.ground_truth(i)
            mask = evaluation_mask(gt, crop=self.config.val_crop or None)
            if self.config.framing == "squash":
                pred = resize_prediction(model.predict_depth(frames.image(i))[0], gt.shape)
            else:  # as the network is trained and predicted: its window, the rest not evaluated
                drive = frames.entries[i].folder
                if drive not in views:
                    views[drive] = Framing((model.height, model.width), self.config.framing).view(
                        drive_camera(frames, i, self.config.camera_height)
                    )
                view = views[drive]
                depth = model.predict_depth(view.to_grid(view.window(frames.image(i))))[0]
                pred = 1.0 / view.to_image(1.0 / depth)  # NaN outside the window
                mask &= np.isfinite(pred)
            if mask.any():
                errors.append(evaluate_scaled(gt, pred, median_scale(gt, pred, mask), mask).abs_rel)
        self.system.train()
        return float(np.mean(errors)) if errors else math.nan

    # ---- the loop --------------------------------------------------------------------------

    def _log(self, row: dict) -> None:
        path = self.out / "log.csv"
        new = not path.exists()
        with open(path, "a", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=["step", "epoch", "loss", "lr", "val_abs_rel", "seconds"])
            if new:
                writer.writeheader()
            writer.writerow(row)
        if self._tensorboard is not None:
            for key in ("loss", "lr", "val_abs_rel"):
                if row.get(key) not in (None, "") and not (
                    isinstance(row[key], float) and math.isnan(row[key])
                ):
                    self._tensorboard.add_scalar(key, row[key], row["step"])

    def _open_logs(self) -> None:
        """The run's config.json and, where tensorboard is installed, its event log (rank 0 only)."""
        self.out.mkdir(parents=True, exist_ok=True)
        self._tensorboard = None
        if self.rank != 0:
            return
        write_json(self.out / "config.json", self.config.as_dict())
        try:
            from torch.utils.tensorboard import SummaryWriter

            self._tensorboard = SummaryWriter(str(self.out / "tensorboard"))
        except ImportError:  # tensorboard is optional: the CSV log has the same scalars
            pass

    def _step(self, inputs: dict, frozen: bool) -> dict:
        """One optimiser step on a batch; its losses (``loss``, and ``road`` with the road term)."""
        if self.config.seeded_steps:  # the automask's tie-breaking noise, whatever came before
            torch.manual_seed(self.config.seed * 1_000_003 + self.step)
        inputs = {k: v.to(self.device) if torch.is_tensor(v) else v for k, v in inputs.items()}
        disparities, poses = self.model(inputs)
        losses = compute_losses(inputs, disparities, poses, self.config)
        self.optimizer.zero_grad()
        losses["loss"].backward()
        if frozen:
            # No gradient, no Adam step (DDP still averages the rest): a fresh pose network
            # learns the motion on the trained depth network before it may change it.
            for module in (self.system.depth_encoder, self.system.depth_decoder):
                for p in module.parameters():
                    p.grad = None
        self.optimizer.step()
        self.step += 1
        return {k: float(losses[k].detach()) for k in ("loss", "road") if k in losses}

    def train(self) -> dict:
        c = self.config
        main = self.rank == 0
        self._open_logs()
        loader_args = dict(batch_size=c.batch_size, num_workers=c.num_workers, drop_last=True)
        start, last = time.perf_counter(), {}
        if self._out_of_budget(start):  # a resumed run that had already spent its steps
            return last
        self.system.train()
        while self.epoch < c.num_epochs:
            self.dataset.set_epoch(self.epoch)
            if self.sampler is not None:
                self.sampler.set_epoch(self.epoch)
            generator = torch.Generator().manual_seed(c.seed + self.epoch)
            loader = DataLoader(
                self.dataset,
                sampler=self.sampler,
                shuffle=self.sampler is None,
                generator=generator,
                **loader_args,
            )
            bar = tqdm(loader, desc=f"epoch {self.epoch}", unit="batch", disable=not main, leave=False)
            for inputs in bar:
                losses = self._step(inputs, self._freeze_depth())
                bar.set_postfix(_bar_fields(losses))
                last = {
                    "step": self.step,
                    "epoch": self.epoch,
                    "loss": losses["loss"],
                    "lr": self.optimizer.param_groups[0]["lr"],
                    "val_abs_rel": "",
                    "seconds": round(time.perf_counter() - start, 1),
                }
                if main and self.step % c.log_frequency == 0:
                    self._log(last)
                if self._out_of_budget(start):
                    break
            self.scheduler.step()
            self.epoch += 1
            if main:
                # Saved before validating: an epoch's training survives a validation that fails.
                if self.epoch % c.save_frequency == 0 or self.epoch == c.num_epochs:
                    self.save()
                val = self.validate()
                last.update(val_abs_rel=val, epoch=self.epoch, seconds=round(time.perf_counter() - start, 1))
                self._log(last)
            if self._out_of_budget(start):
                if main and self.epoch % c.save_frequency != 0:
                    self.save()
                break
        if self._tensorboard is not None:
            self._tensorboard.close()
        return last

    def _freeze_depth(self) -> bool:
        """Whether this step trains the pose network alone (``freeze_depth_epochs``/``_steps``); the
        depth network's modes follow (a frozen ResNet's batch-norm statistics stay too)."""
        c = self.config
        frozen = self.epoch < c.freeze_depth_epochs or self.step < c.freeze_depth_steps
        for module in (self.system.depth_encoder, self.system.depth_decoder):
            module.train(not frozen)
        return frozen

    def _out_of_budget(self, start: float) -> bool:
        c = self.config
        if c.max_steps and self.step >= c.max_steps:
            return True
        return bool(c.max_minutes) and (time.perf_counter() - start) / 60.0 >= c.max_minutes

    def parameter_checksum(self) -> float:
        """Sum of all parameters (replicas of a DDP run must agree on it)."""
        return float(sum(p.detach().double().sum() for p in self.system.parameters()))
