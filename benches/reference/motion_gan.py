"""PyTorch reference of motion-studio's model and its stage-2 training iteration.

A side-by-side peer of the Rust code (burn 0.22, flex backend), for a CPU speed
comparison only: it is not part of the studio and not in its test suite. The Rust
sources are the spec, and each piece names the file it mirrors:

- `src/model/config.rs`   -> ModelConfig, TrainConfig (the defaults)
- `src/model/lstm.rs`     -> FusedLSTM (hand-rolled) and TorchLSTM (torch.nn.LSTM)
- `src/model/generator.rs`-> FrameDecoder, Generator (forward, forward_bounded)
- `src/model/classifier.rs`, `src/model/discriminator.rs` -> SequenceNet, Classifier,
  Discriminator, motion_features
- `src/model/critic.rs`, `src/train/stage1.rs` -> Critic, Trainer.stage1_iteration
  (run once before stage 2, as benches/model.rs does)
- `src/train/stage2.rs`, `src/train/mod.rs` -> Trainer.stage2_iteration
- `src/train/data.rs`     -> TrainingSet (normalisation, sample_windows, sample_frames)
- `src/sample.rs`         -> Sampler.sample (bound 1.0)
- `benches/model.rs`      -> hdm05_shaped_set (the synthetic clips)

The shipped model (`assets/hdm05.ckpt`'s header: read_checkpoint_header,
shipped_configs) adds, each off by default so that the old configuration computes
what it did:

- `src/model/fk.rs`       -> PoseFK (rotation decoder output -> positions, and the
  sampler's rotation_features / output_rotations)
- `src/model/generator.rs`-> Generator.latent_path (latent_leak), smoothed
  (latent_smoothing), forward_windows (the rollout cut to windows)
- `src/train/stage2.rs`   -> Trainer.stage2_step with rollout and pose_accel_weight
- `src/sample/mod.rs`, `src/model/inference/mod.rs` -> Sampler.sample_at (a clip at
  another frame rate: span, interpolate, decode_frames, kinematics, at_rate)

Shapes: B batch, T frames, D pose features, K classes, L latent, Z noise, H LSTM units,
R rig joints (rotation features 3 + 6R), J position joints (D = 3J).

`python motion_gan.py` runs self-checks (parameter counts against the hand-computed
Rust counts, the two LSTM implementations against each other, one finite iteration;
for the shipped model: rigid FK, the batched FK and filters against their step-by-step
mirrors, one finite shipped iteration, a 64-frame clip at 30 fps).
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import nn

# --------------------------------------------------------------------------- config


@dataclass
class ModelConfig:
    """src/model/config.rs ModelConfig defaults (HDM05 shape: K = 11, D = 57)."""

    classes: int = 11
    pose_dim: int = 57
    latent: int = 12
    noise: int = 64
    generator_hidden: int = 256
    decoder_hidden: int = 1024
    sequence_hidden: int = 64
    head_hidden: int = 256
    critic_hidden: int = 1024
    residual: bool = True
    velocity_scale: float = 1.0
    v_clip: float = 1.0
    # The shipped model's additions (0 / False: the paper's model, as before).
    # lambda of h_{t+1} = (1 - lambda) h_t + v_t.
    latent_leak: float = 0.0
    # The pole a of sampling's low-pass on the latent path (two passes; 0: none).
    latent_smoothing: float = 0.0
    # LSTM steps sampling runs, and drops, before a clip's first frame (0: none).
    lstm_warmup: int = 0
    # The decoder outputs 3 + 6R rotation features that forward kinematics turns into D.
    rotations: bool = False
    rotation_dim: int = 0

    @property
    def decoder_dim(self) -> int:
        """config.rs decoder_dim: the rotation features, or D."""
        return self.rotation_dim if self.rotations else self.pose_dim


@dataclass
class TrainConfig:
    """src/model/config.rs TrainConfig defaults (the stage-2 and stage-1 parts)."""

    stage1_lr: float = 1e-3
    stage2_lr: float = 1e-4
    beta1: float = 0.5
    beta2: float = 0.9
    # burn's AdamConfig default epsilon (PyTorch's is 1e-8).
    adam_eps: float = 1e-5
    stage1_batch: int = 64
    stage2_batch: int = 32
    window: int = 32
    critic_steps: int = 5
    gp_lambda: float = 10.0
    g_steps: int = 2
    pose_smooth_weight: float = 1e-4
    latent_smooth_weight: float = 0.1
    latent_box_weight: float = 1.0
    cycle_weight: float = 0.01
    pair_real_with_classifier_label: bool = True
    # The shipped model's additions (0: off, as before).
    # Frames G runs in stage 2 before each clip is cut to a window (<= window: none).
    rollout: int = 0
    # Weight of sum_t ||x_{t+1} - 2 x_t + x_{t-1}||^2 (per clip, batch mean).
    pose_accel_weight: float = 0.0
    # Stage 1's weight of PoseFK.orthonormality (rotation decoders).
    rotation_norm_weight: float = 0.0


def read_checkpoint_header(path: str) -> dict:
    """The JSON header of a checkpoint (src/checkpoint/mod.rs): the 8-byte magic
    `MSCKPT\\r\\n`, the header's length (u64, little-endian), the header object; the
    weights after it are not read (the bench uses fresh ones)."""
    with open(path, "rb") as f:
        head = f.read(16)
        if len(head) < 16 or head[:8] != b"MSCKPT\r\n":
            raise ValueError(f"{path}: not a motion-studio checkpoint")
        text = f.read(int.from_bytes(head[8:16], "little")).decode("utf-8")
    header, _ = json.JSONDecoder().raw_decode(text[text.index("{") :])
    return header


def shipped_configs(header: dict) -> tuple[ModelConfig, TrainConfig]:
    """ModelConfig and TrainConfig from a checkpoint header's `model` and `train`
    (keys this reference has no field for are left out; the options it does not
    mirror must be off)."""
    model, train = header["model"], header["train"]
    for key in ("pose_space", "actor"):
        if model.get(key):
            raise ValueError(f"the reference does not mirror model.{key}")
    if train.get("mix_clips", 0) or train.get("finetune_decoder"):
        raise ValueError("the reference does not mirror mix_clips or finetune_decoder")
    fields = lambda cls: {f.name for f in dataclasses.fields(cls)}  # noqa: E731
    m = ModelConfig(**{k: v for k, v in model.items() if k in fields(ModelConfig)})
    t = TrainConfig(**{k: v for k, v in train.items() if k in fields(TrainConfig)})
    return m, t


def shipped_checkpoint() -> str:
    """assets/hdm05.ckpt of this repository."""
    here = os.path.dirname(os.path.abspath(__file__))
    return os.path.join(here, "..", "..", "assets", "hdm05.ckpt")


# ----------------------------------------------------------------------------- LSTM


class FusedLSTM(nn.Module):
    """src/model/lstm.rs, hand-rolled: one fused input projection (with the gate
    biases) and one fused recurrent projection (no bias), gate order i, f, g, o,
    forget bias 1, zero initial state.

    The Rust layer projects the input step by step (a burn autodiff artefact, see its
    comment); here the input projection of all steps is one matmul, which is the same
    arithmetic and what a PyTorch user would write.
    """

    def __init__(self, d_input: int, d_hidden: int):
        super().__init__()
        self.d_hidden = d_hidden
        self.input = nn.Linear(d_input, 4 * d_hidden)  # [F] -> [4H], with bias
        self.recurrent = nn.Linear(d_hidden, 4 * d_hidden, bias=False)  # [H] -> [4H]
        k = 1.0 / math.sqrt(d_hidden)
        with torch.no_grad():
            self.input.weight.uniform_(-k, k)
            self.recurrent.weight.uniform_(-k, k)
            self.input.bias.zero_()
            self.input.bias[d_hidden : 2 * d_hidden] = 1.0

    def forward(self, x: torch.Tensor, reverse: bool = False) -> torch.Tensor:
        # x: [B, S, F] -> [B, S, H] (outputs aligned with the input steps either way)
        batch, steps, _ = x.shape
        gates_x = self.input(x)  # [B, S, 4H]
        h = x.new_zeros(batch, self.d_hidden)  # [B, H]
        c = x.new_zeros(batch, self.d_hidden)  # [B, H]
        order = range(steps - 1, -1, -1) if reverse else range(steps)
        outputs = [None] * steps
        for t in order:
            gates = gates_x[:, t] + self.recurrent(h)  # [B, 4H]
            i, f, g, o = gates.chunk(4, dim=1)  # 4 x [B, H]
            c = torch.sigmoid(f) * c + torch.sigmoid(i) * torch.tanh(g)
            h = torch.sigmoid(o) * torch.tanh(c)
            outputs[t] = h
        return torch.stack(outputs, dim=1)  # [B, S, H]


class TorchLSTM(nn.Module):
    """torch.nn.LSTM set up to compute exactly FusedLSTM's function.

    nn.LSTM has the same gate order (i, f, g, o) and the same U(-1/sqrt(H), 1/sqrt(H))
    weight init, but two biases (b_ih, b_hh) initialised uniformly. Here b_ih holds the
    Rust layer's gate bias (0, forget gate 1) and b_hh is zero and frozen
    (requires_grad False), so the trainable parameters and the arithmetic are the Rust
    layer's. bidirectional=True is two independent directions, outputs concatenated
    [forward, backward] per step, as SequenceNet does in Rust.
    """

    def __init__(self, d_input: int, d_hidden: int, bidirectional: bool = False):
        super().__init__()
        self.lstm = nn.LSTM(
            d_input, d_hidden, batch_first=True, bidirectional=bidirectional
        )
        h = d_hidden
        for name, p in self.lstm.named_parameters():
            with torch.no_grad():
                if name.startswith("bias_ih"):
                    p.zero_()
                    p[h : 2 * h] = 1.0
                elif name.startswith("bias_hh"):
                    p.zero_()
            if name.startswith("bias_hh"):
                p.requires_grad_(False)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        # x: [B, S, F] -> [B, S, H] (or [B, S, 2H] bidirectional)
        out, _ = self.lstm(x)
        return out


def frozen_lstm_params(module: nn.Module) -> int:
    """Parameters that exist only because nn.LSTM has a second bias (b_hh, frozen 0)."""
    return sum(
        p.numel()
        for name, p in module.named_parameters()
        if name.split(".")[-1].startswith("bias_hh")
    )


# ------------------------------------------------------------- forward kinematics

ROOT_VALUES = 3  # dataset/rig.rs: the root's height and its travel (x, z) per frame
TRAVEL = (1, 2)  # dataset/features.rs TRAVEL: the travel's columns (both feature sets)


def _unit(v: torch.Tensor) -> torch.Tensor:
    # v: [..., 3] -> v / |v|, with fk.rs unit()'s floor under |v|
    return v / (v.square().sum(dim=-1, keepdim=True) + 1e-12).sqrt()


def rotation_matrices(six: torch.Tensor) -> torch.Tensor:
    """Gram-Schmidt on each 6-vector's two 3-vectors (fk.rs rotation_matrices):
    six [..., 6] -> matrices [..., 3, 3] with columns unit(a), unit(b - c0 (c0.b)),
    c0 x c1."""
    a, b = six[..., :3], six[..., 3:6]
    c0 = _unit(a)
    c1 = _unit(b - c0 * (c0 * b).sum(dim=-1, keepdim=True))
    c2 = torch.linalg.cross(c0, c1, dim=-1)
    return torch.stack([c0, c1, c2], dim=-1)  # [..., 3, 3], column k = c_k


def _rotation_arc(u: torch.Tensor, v: torch.Tensor, flip: torch.Tensor) -> torch.Tensor:
    """glam Quat::from_rotation_arc(u, v) as a matrix: the shortest arc from unit u to
    unit v, identity where they (nearly) agree, half a turn about `flip` (u's
    any_orthonormal_vector) where they (nearly) oppose. u, flip: [E, 3], v: [N, E, 3]
    -> [N, E, 3, 3]. For unit u, v the quaternion (u x v, 1 + u.v) normalised is
    I + [c]x + [c]x^2 / (1 + u.v) (Rodrigues), [c]x^2 = c c^T - |c|^2 I."""
    eye = torch.eye(3, dtype=v.dtype)
    dot = (u * v).sum(dim=-1)[..., None, None]  # [N, E, 1, 1]
    c = torch.linalg.cross(u.expand_as(v), v, dim=-1)  # [N, E, 3]
    zero = torch.zeros_like(c[..., 0])
    cx, cy, cz = c.unbind(dim=-1)
    skew = torch.stack(
        [zero, -cz, cy, cz, zero, -cx, -cy, cx, zero], dim=-1
    ).unflatten(-1, (3, 3))  # [N, E, 3, 3]
    outer = c[..., :, None] * c[..., None, :]  # [N, E, 3, 3]
    sq = c.square().sum(dim=-1)[..., None, None]
    arc = eye + skew + (outer - sq * eye) / (1 + dot).clamp_min(1e-30)
    half_turn = 2 * flip[:, :, None] * flip[:, None, :] - eye  # [E, 3, 3]
    one_minus_eps = 1.0 - 2.0 * 1.1920929e-07
    arc = torch.where(dot < -one_minus_eps, half_turn, arc)
    return torch.where(dot > one_minus_eps, eye, arc)


class PoseFK(nn.Module):
    """src/model/fk.rs PoseFk: the rig and the two normalisations between which the
    rotation decoder's output is turned into position features. No parameters.

    forward() is PoseFk::forward_generic (the arithmetic of the fused CPU op in
    fk_op.rs), with the joints batched: Gram-Schmidt on all R joints in one op and the
    rig walked a tree level at a time as 3x4 frames [G | p] (joint_positions), which
    is the same function as forward_generic's joint-by-joint walk (forward_steps,
    checked against it in the self-test)."""

    def __init__(self, parents, offsets, subset, rot_mean, rot_std, pos_mean, pos_std):
        super().__init__()
        parents, subset = [int(p) for p in parents], [int(j) for j in subset]
        joints = len(parents)
        if parents[0] != -1 or any(not 0 <= p < j for j, p in enumerate(parents[1:], 1)):
            raise ValueError("the rig's parents must come before their children")
        if subset[0] != 0:
            raise ValueError("the rig's subset must start at its root")
        self.parents, self.subset, self.joints = parents, subset, joints
        self.has_children = [False] * joints
        for p in parents[1:]:
            self.has_children[p] = True
        f32 = lambda v: torch.tensor(v, dtype=torch.float32)  # noqa: E731
        self.register_buffer("offsets", f32(offsets))  # [R, 3]
        self.register_buffer("rot_mean", f32(rot_mean))  # [3 + 6R]
        self.register_buffer("rot_std", f32(rot_std))
        self.register_buffer("pos_mean", f32(pos_mean))  # [3J]
        self.register_buffer("pos_std", f32(pos_std))
        if self.rot_mean.numel() != ROOT_VALUES + 6 * joints:
            raise ValueError("the rotation normalisation must have 3 + 6R values")
        if self.pos_mean.numel() != 3 * len(subset):
            raise ValueError("the position normalisation must have 3 per subset joint")

        # Tree levels: level k holds the joints k bones below the root, and each
        # level's joints are a block of `order` (the joints in level order). For each
        # level k >= 1: where its block starts in `order`, its size, and each joint's
        # parent as an index into level k-1's block.
        depth = [0] * joints
        for j in range(1, joints):
            depth[j] = depth[parents[j]] + 1
        levels = [[j for j in range(joints) if depth[j] == k] for k in range(max(depth) + 1)]
        self.order = [j for level in levels for j in level]
        self.levels = []
        at = 1
        for k in range(1, len(levels)):
            above = levels[k - 1]
            index = [above.index(parents[j]) for j in levels[k]]
            # None: the parents are the level above, in order (no gather needed).
            same = index == list(range(len(above)))
            index = None if same else torch.tensor(index, dtype=torch.long)
            self.levels.append((at, len(levels[k]), index))
            at += len(levels[k])
        self.register_buffer("order_index", torch.tensor(self.order, dtype=torch.long))
        # Each joint's rest offset as the last column of its local [L | o] (level order).
        self.register_buffer("offsets_in_order", self.offsets[self.order_index][:, :, None])
        self.register_buffer("last_column", torch.tensor([0.0, 0.0, 0.0, 1.0]))
        self.subset_in_order = torch.tensor(
            [self.order.index(j) for j in subset[1:]], dtype=torch.long
        )
        # rotation_features: a leaf's 6 values are the data's mean rotation.
        leaf = torch.zeros(ROOT_VALUES + 6 * joints, dtype=torch.bool)
        for j in range(joints):
            if not self.has_children[j]:
                leaf[ROOT_VALUES + 6 * j : ROOT_VALUES + 6 * j + 6] = True
        self.register_buffer("leaf_mask", leaf)
        self.used = torch.tensor(
            [float(j == 0 or self.has_children[j]) for j in range(joints)]
        )  # orthonormality's joints

        # output_rotations' end joints (fk.rs end_joints): the joint, its bone (unit,
        # its frame), its mean rotation, where that points the bone, and the axis of
        # a half turn about a vector orthogonal to that.
        ends, bones = [], []
        for j in range(1, joints):
            if not self.has_children[j]:
                continue
            children = [c for c in range(joints) if parents[c] == j]
            if any(self.has_children[c] for c in children):
                continue
            norm = lambda o: math.sqrt(sum(x * x for x in o))  # noqa: E731
            first = [float(x) for x in offsets[children[0]]]
            if not norm(first) > 0:
                continue
            bone = [x / norm(first) for x in first]

            def along(c):
                o = [float(x) for x in offsets[c]]
                n = norm(o)
                return n > 0 and sum(a * b / n for a, b in zip(o, bone)) > 1.0 - 1e-6

            if all(along(c) for c in children):
                ends.append(j)
                bones.append(bone)
        self.end_joints = ends
        if ends:
            cols = [ROOT_VALUES + 6 * j + k for j in ends for k in range(6)]
            self.register_buffer("end_columns", torch.tensor(cols, dtype=torch.long))  # [6E]
            self.register_buffer("end_bones", f32(bones))  # [E, 3]
            mean6 = self.rot_mean[self.end_columns].reshape(len(ends), 6)
            mean_rot = rotation_matrices(mean6)  # [E, 3, 3]
            mean_bone = (mean_rot @ self.end_bones[:, :, None]).squeeze(-1)  # [E, 3]
            # glam any_orthonormal_vector
            x, y, z = mean_bone.unbind(dim=-1)
            sign = torch.where(z >= 0, 1.0, -1.0)
            a = -1.0 / (sign + z)
            flip = torch.stack([x * y * a, sign + y * y * a, -y], dim=-1)
            self.register_buffer("end_mean_rot", mean_rot)
            self.register_buffer("end_mean_bone", mean_bone)
            self.register_buffer("end_flip", flip)

    @classmethod
    def from_header(cls, header: dict) -> "PoseFK":
        """checkpoint/data_info.rs DataInfo::pose_fk: the rig and rotation
        normalisation of `data.rotations`, the position normalisation of `data`."""
        rot = header["data"]["rotations"]
        rig = rot["rig"]
        data = header["data"]
        return cls(
            rig["parents"],
            rig["offsets"],
            rig["subset"],
            rot["norm_mean"],
            rot["norm_std"],
            data["norm_mean"],
            data["norm_std"],
        )

    @property
    def rotation_dim(self) -> int:
        return ROOT_VALUES + 6 * self.joints

    def joint_positions(self, raw: torch.Tensor) -> torch.Tensor:
        """Every joint's position, the root at 0 (rig.rs positions, root-relative).
        raw: [N, 3 + 6R] un-normalised rotation features -> [N, R, 3] in level order.

        Each joint's world frame is a 3x4 [G | p]; a level's frames are its parents'
        times the joints' local [L | o]: G_j = G_parent L_j, p_j = G_parent o_j +
        p_parent, one batched product a level. (A leaf's G_j is made and never used.)"""
        n = raw.shape[0]
        local = rotation_matrices(raw[:, ROOT_VALUES:].reshape(n, self.joints, 6))
        local = local[:, self.order_index]  # [N, R, 3, 3] in level order
        frames = torch.cat(
            [local, self.offsets_in_order.expand(n, -1, -1, -1)], dim=3
        )  # [N, R, 3, 4]: [L_j | o_j]
        # The root's world frame: its rotation at position 0.
        world = frames[:, :1] * torch.tensor([1.0, 1.0, 1.0, 0.0])  # [N, 1, 3, 4]
        every = [world]
        for at, size, parent in self.levels:
            above = world if parent is None else world[:, parent]  # [N, n_k, 3, 4]
            world = above[..., :3] @ frames[:, at : at + size] + above * self.last_column
            every.append(world)
        return torch.cat(every, dim=1)[..., 3]  # [N, R, 3]

    def raw_positions(self, raw: torch.Tensor) -> torch.Tensor:
        """rig.rs position_features: raw [N, 3 + 6R] -> [N, 3J] un-normalised: the
        root's 3 raw values, then the subset's joints but the root."""
        positions = self.joint_positions(raw)[:, self.subset_in_order]  # [N, J-1, 3]
        return torch.cat([raw[:, :ROOT_VALUES], positions.flatten(1)], dim=1)

    def forward(self, r: torch.Tensor) -> torch.Tensor:
        # r: [N, 3 + 6R] normalised rotation features -> [N, 3J] normalised positions
        raw = r * self.rot_std + self.rot_mean
        return (self.raw_positions(raw) - self.pos_mean) / self.pos_std

    def forward_steps(self, r: torch.Tensor) -> torch.Tensor:
        """PoseFk::forward_generic as it is written, joint by joint (the self-test's
        reference for forward). r: [N, 3 + 6R] -> [N, 3J]"""
        n = r.shape[0]
        raw = r * self.rot_std + self.rot_mean
        rot, pos = [], []
        for j in range(self.joints):
            local = rotation_matrices(raw[:, ROOT_VALUES + 6 * j : ROOT_VALUES + 6 * j + 6])
            if j == 0:
                rot.append(local)
                pos.append(raw.new_zeros(n, 3))
                continue
            p = self.parents[j]
            moved = (rot[p] * self.offsets[j].reshape(1, 1, 3)).sum(dim=2)  # [N, 3]
            pos.append(pos[p] + moved)
            rot.append(rot[p] @ local if self.has_children[j] else local)
        out = torch.cat([raw[:, :ROOT_VALUES]] + [pos[j] for j in self.subset[1:]], dim=1)
        return (out - self.pos_mean) / self.pos_std

    def orthonormality(self, r: torch.Tensor) -> torch.Tensor:
        """fk.rs orthonormality: ||M^T M - I||^2 of each joint's two raw 6-D columns,
        averaged over frames and the joints with children (and the root).
        r: [N, 3 + 6R] -> []"""
        n = r.shape[0]
        raw = r * self.rot_std + self.rot_mean
        six = raw[:, ROOT_VALUES:].reshape(n, self.joints, 2, 3)
        a, b = six[:, :, 0], six[:, :, 1]
        aa = a.square().sum(dim=-1) - 1.0  # [N, R]
        bb = b.square().sum(dim=-1) - 1.0
        ab = (a * b).sum(dim=-1)
        error = aa.square() + bb.square() + 2.0 * ab.square()
        count = max(float(self.used.sum()), 1.0)
        return (error * self.used).sum() / (n * count)

    def rotation_features(self, r: torch.Tensor) -> torch.Tensor:
        """fk.rs rotation_features: r [N, 3 + 6R] normalised -> un-normalised, each
        leaf's 6 values set to the data's mean rotation of that joint."""
        raw = r * self.rot_std + self.rot_mean
        return torch.where(self.leaf_mask, self.rot_mean, raw)

    def output_rotations(self, r: torch.Tensor) -> torch.Tensor:
        """fk.rs output_rotations: rotation_features, with each end joint set to its
        mean rotation swung along the shortest arc to where the decoded rotation points
        the bone (positions unchanged). r: [N, 3 + 6R] -> [N, 3 + 6R] un-normalised"""
        raw = self.rotation_features(r)
        if not self.end_joints:
            return raw
        n, ends = raw.shape[0], len(self.end_joints)
        decoded = rotation_matrices(raw[:, self.end_columns].reshape(n, ends, 6))
        points = _unit((decoded @ self.end_bones[:, :, None]).squeeze(-1))  # [N, E, 3]
        swing = _rotation_arc(self.end_mean_bone, points, self.end_flip)  # [N, E, 3, 3]
        turned = swing @ self.end_mean_rot  # [N, E, 3, 3]
        six = torch.cat([turned[..., 0], turned[..., 1]], dim=-1)  # [N, E, 6]
        return raw.index_copy(1, self.end_columns, six.reshape(n, 6 * ends))

    def positions_of(self, raw: torch.Tensor) -> torch.Tensor:
        """fk.rs positions_of: raw [N, 3 + 6R] (as output_rotations gives them) ->
        [N, 3J] normalised position features."""
        return (self.raw_positions(raw) - self.pos_mean) / self.pos_std


# ------------------------------------------------------------------------ generator


def _dense(d_in: int, d_out: int) -> nn.Linear:
    """Linear with weights N(0, 0.02), bias 0 (generator.rs GeneratorConfig.init)."""
    layer = nn.Linear(d_in, d_out)
    with torch.no_grad():
        layer.weight.normal_(0.0, 0.02)
        layer.bias.zero_()
    return layer


class FrameDecoder(nn.Module):
    """GSDC: [h_t, y] -> Linear -> BatchNorm -> ReLU -> Linear -> x_t, shared by all
    frames (generator.rs FrameDecoder). BatchNorm eps 1e-5, momentum 0.1 (burn's).
    A rotation decoder's last layer outputs 3 + 6R rotation features, which `fk`
    (PoseFK, no parameters) turns into the D position features."""

    def __init__(self, cfg: ModelConfig, fk: PoseFK | None = None):
        super().__init__()
        if cfg.rotations and (fk is None or fk.rotation_dim != cfg.rotation_dim):
            raise ValueError("a rotation decoder needs the PoseFK of its rig")
        self.fc1 = _dense(cfg.latent + cfg.classes, cfg.decoder_hidden)
        self.norm = nn.BatchNorm1d(cfg.decoder_hidden, eps=1e-5, momentum=0.1)
        self.act = nn.ReLU()
        self.fc2 = _dense(cfg.decoder_hidden, cfg.decoder_dim)
        self.fk = fk if cfg.rotations else None

    def forward_features(self, h: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
        # h: [N, L], y: [N, K] -> [N, 3 + 6R] (or [N, D]): the last layer's output
        x = self.fc1(torch.cat([h, y], dim=1))  # [N, hidden]
        return self.fc2(self.act(self.norm(x)))

    def forward(self, h: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
        # h: [N, L], y: [N, K] -> poses [N, D]
        out = self.forward_features(h, y)
        return out if self.fk is None else self.fk(out)


_CACHE: dict = {}


def _decay_matrix(keep: float, steps: int) -> tuple[torch.Tensor, torch.Tensor]:
    """generator.rs latent_path's leaky path as a product: h_t = keep^t h_0 +
    sum_{s<t} keep^(t-1-s) v_s. -> decay [T-1, T-1] (lower triangular, keep^(i-s)) and
    start [1, T-1, 1] (keep^(i+1)), powers in float64 as Rust's powi, then f32."""
    key = ("decay", keep, steps)
    if key not in _CACHE:
        powers = torch.tensor([keep**n for n in range(steps + 1)], dtype=torch.float64)
        i = torch.arange(steps)
        lag = i[:, None] - i[None, :]
        decay = torch.where(lag >= 0, powers[lag.clamp_min(0)], 0.0).float()
        _CACHE[key] = (decay, powers[1:].float().reshape(1, steps, 1))
    return _CACHE[key]


def _smoothing_matrix(a: float, frames: int) -> torch.Tensor:
    """generator.rs smoothed as a product: SMOOTHING_PASSES = 2 passes of
    s_t = a s_{t-1} + (1 - a) h_t from s_1 = h_1, a linear map of the path, built in
    float64 once per length. -> [T, T] (f32)"""
    key = ("smooth", a, frames)
    if key not in _CACHE:
        one = torch.zeros(frames, frames, dtype=torch.float64)
        one[0, 0] = 1.0
        for t in range(1, frames):
            one[t] = a * one[t - 1]
            one[t, t] += 1.0 - a
        _CACHE[key] = (one @ one).float()
    return _CACHE[key]


class Generator(nn.Module):
    """G = SLTC (LSTM over [xi_t, y] + v head) and GSDC (frame decoder)."""

    def __init__(self, cfg: ModelConfig, lstm_impl: str = "torch", fk: PoseFK | None = None):
        super().__init__()
        self.cfg = cfg
        d_in = cfg.noise + cfg.classes
        self.lstm_impl = lstm_impl
        if lstm_impl == "torch":
            self.lstm = TorchLSTM(d_in, cfg.generator_hidden)
        elif lstm_impl == "fused":
            self.lstm = FusedLSTM(d_in, cfg.generator_hidden)
        else:
            raise ValueError(f"unknown lstm_impl {lstm_impl!r}")
        self.head = _dense(cfg.generator_hidden, cfg.latent)
        self.decoder = FrameDecoder(cfg, fk)

    def latent_path(
        self,
        y: torch.Tensor,
        h0: torch.Tensor,
        noise: torch.Tensor,
        bound: float | None = None,
        warmup: int = 0,
    ):
        """generator.rs latent_path: y [B, K], h0 [B, L], noise [B, W + T-1, Z] ->
        latents [B, T, L], velocities [B, T-1, L] (v_t on the plain residual path, the
        path's differences on a leaky or bounded one); the LSTM's first W = `warmup`
        outputs are dropped."""
        batch, run, _ = noise.shape
        steps = run - warmup
        classes = y.shape[1]
        y_steps = y.unsqueeze(1).expand(batch, run, classes)  # [B, W + T-1, K]
        out = self.lstm(torch.cat([noise, y_steps], dim=2))[:, warmup:]  # [B, T-1, H]
        step = self.head(out)  # [B, T-1, L]
        h0_3 = h0.unsqueeze(1)  # [B, 1, L]
        leak = self.cfg.latent_leak
        if self.cfg.residual:
            v = step.clamp(-self.cfg.v_clip, self.cfg.v_clip)  # [B, T-1, L]
            if bound is not None:
                # forward_bounded: h_{t+1} = clamp((1 - leak) h_t + v_t, -b, b), step by step.
                path = [h0_3.clamp(-bound, bound)]
                if leak == 0.0:
                    for t in range(steps):
                        path.append((path[t] + v[:, t : t + 1]).clamp(-bound, bound))
                else:
                    keep = 1.0 - leak
                    for t in range(steps):
                        nxt = torch.add(v[:, t : t + 1], path[t], alpha=keep)
                        path.append(nxt.clamp_(-bound, bound))
                latents = torch.cat(path, dim=1)  # [B, T, L]
                velocities = latents[:, 1:] - latents[:, :-1]  # [B, T-1, L]
            elif leak > 0.0:
                # h_t = keep^t h_0 + sum_{s<t} keep^(t-1-s) v_s: one product with a
                # lower-triangular matrix of powers (as Rust computes it).
                decay, start = _decay_matrix(1.0 - leak, steps)
                path = decay @ v + h0_3 * start  # [B, T-1, L]
                latents = torch.cat([h0_3, path], dim=1)  # [B, T, L]
                velocities = latents[:, 1:] - latents[:, :-1]
            else:
                # h_{t+1} = h_t + v_t: h_0 plus the running sum of the steps.
                latents = torch.cat([h0_3, h0_3 + v.cumsum(dim=1)], dim=1)  # [B, T, L]
                velocities = v
        else:
            latents = torch.cat([h0_3, step], dim=1)
            velocities = latents[:, 1:] - latents[:, :-1]
        return latents, velocities

    def smoothed(self, latents: torch.Tensor) -> torch.Tensor:
        # latents: [B, T, L] -> [B, T, L] through sampling's low-pass (generator.rs smoothed)
        return _smoothing_matrix(self.cfg.latent_smoothing, latents.shape[1]) @ latents

    def decode(self, latents: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
        # latents: [B, T, L], y: [B, K] -> poses [B, T, D]. The decoder sees every frame
        # of every clip as one batch: [B*T, L] -> [B*T, D].
        batch, frames, _ = latents.shape
        classes = y.shape[1]
        flat_h = latents.reshape(batch * frames, self.cfg.latent)
        flat_y = y.unsqueeze(1).expand(batch, frames, classes).reshape(-1, classes)
        return self.decoder(flat_h, flat_y).reshape(batch, frames, -1)  # [B, T, D]

    def forward(
        self,
        y: torch.Tensor,
        h0: torch.Tensor,
        noise: torch.Tensor,
        bound: float | None = None,
        smooth: bool = False,
    ):
        # y: [B, K], h0: [B, L], noise: [B, T-1, Z]
        # -> poses [B, T, D], latents [B, T, L], velocities [B, T-1, L]
        # (generator.rs forward; forward_bounded with `bound` and `smooth`, whose
        # noise starts with the LSTM's warm-up steps)
        warmup = self.cfg.lstm_warmup if smooth else 0
        latents, velocities = self.latent_path(y, h0, noise, bound, warmup)
        if smooth and self.cfg.latent_smoothing > 0.0:
            latents = self.smoothed(latents)
            velocities = latents[:, 1:] - latents[:, :-1]
        poses = self.decode(latents, y)  # [B, T, D]
        return poses, latents, velocities

    def forward_windows(
        self,
        y: torch.Tensor,
        h0: torch.Tensor,
        noise: torch.Tensor,
        starts: torch.Tensor,
        window: int,
    ):
        """generator.rs forward_windows: G run for T = noise steps + 1 frames, each clip
        b cut to the `window` frames from starts[b] BEFORE decoding (the decoder runs
        on the windows alone). y [B, K], h0 [B, L], noise [B, T-1, Z], starts [B] ->
        poses [B, W, D], latents [B, W, L], velocities [B, W-1, L]"""
        latents, velocities = self.latent_path(y, h0, noise)
        rows = torch.arange(y.shape[0])[:, None]  # [B, 1]
        at = starts[:, None] + torch.arange(window)  # [B, W]
        latents = latents[rows, at]  # [B, W, L]
        velocities = velocities[rows, at[:, :-1]]  # [B, W-1, L]
        return self.decode(latents, y), latents, velocities


# --------------------------------------------------------- classifier, discriminator


def motion_features(x: torch.Tensor, velocity_scale: float) -> torch.Tensor:
    # x: [B, T, D] -> [B, T-1, 2D] = [x_t, s (x_{t+1} - x_t)]
    now, nxt = x[:, :-1], x[:, 1:]
    return torch.cat([now, (nxt - now) * velocity_scale], dim=2)


class SequenceNet(nn.Module):
    """BiLSTM over per-step features, mean-pooled over time, then Linear -> ReLU ->
    Linear (classifier.rs SequenceNet; the head uses the default Linear init, which is
    Kaiming-uniform in both burn and PyTorch)."""

    def __init__(
        self, d_input: int, hidden: int, head_hidden: int, d_output: int, lstm_impl: str
    ):
        super().__init__()
        self.lstm_impl = lstm_impl
        if lstm_impl == "torch":
            self.bilstm = TorchLSTM(d_input, hidden, bidirectional=True)
        elif lstm_impl == "fused":
            self.forward_lstm = FusedLSTM(d_input, hidden)
            self.backward_lstm = FusedLSTM(d_input, hidden)
        else:
            raise ValueError(f"unknown lstm_impl {lstm_impl!r}")
        self.fc1 = nn.Linear(2 * hidden, head_hidden)
        self.act = nn.ReLU()
        self.fc2 = nn.Linear(head_hidden, d_output)

    def forward(self, features: torch.Tensor) -> torch.Tensor:
        # features: [B, S, F] -> [B, outputs]
        if self.lstm_impl == "torch":
            both = self.bilstm(features)  # [B, S, 2H]
        else:
            both = torch.cat(
                [self.forward_lstm(features), self.backward_lstm(features, reverse=True)],
                dim=2,
            )  # [B, S, 2H]
        pooled = both.mean(dim=1)  # [B, 2H]
        return self.fc2(self.act(self.fc1(pooled)))  # [B, outputs]


class Classifier(nn.Module):
    """C: x [B, T, D] -> logits [B, K]."""

    def __init__(self, cfg: ModelConfig, lstm_impl: str = "torch"):
        super().__init__()
        self.velocity_scale = cfg.velocity_scale
        self.net = SequenceNet(
            2 * cfg.pose_dim, cfg.sequence_hidden, cfg.head_hidden, cfg.classes, lstm_impl
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        # x: [B, T, D] -> [B, K]
        return self.net(motion_features(x, self.velocity_scale))


class Discriminator(nn.Module):
    """D: (x [B, T, D], y [B, K]) -> logit [B, 1]; per step [x_t, x_{t+1} - x_t, y]."""

    def __init__(self, cfg: ModelConfig, lstm_impl: str = "torch"):
        super().__init__()
        self.velocity_scale = cfg.velocity_scale
        self.net = SequenceNet(
            2 * cfg.pose_dim + cfg.classes,
            cfg.sequence_hidden,
            cfg.head_hidden,
            1,
            lstm_impl,
        )

    def forward(self, x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
        # x: [B, T, D], y: [B, K] -> [B, 1]
        features = motion_features(x, self.velocity_scale)  # [B, T-1, 2D]
        batch, steps, _ = features.shape
        y_steps = y.unsqueeze(1).expand(batch, steps, y.shape[1])  # [B, T-1, K]
        return self.net(torch.cat([features, y_steps], dim=2))


class Critic(nn.Module):
    """Stage-1 WGAN critic: [pose, y] -> Linear -> ReLU -> Linear 1 (critic.rs)."""

    def __init__(self, cfg: ModelConfig):
        super().__init__()
        self.fc1 = nn.Linear(cfg.pose_dim + cfg.classes, cfg.critic_hidden)
        self.act = nn.ReLU()
        self.fc2 = nn.Linear(cfg.critic_hidden, 1)

    def forward(self, pose: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
        # pose: [N, D], y: [N, K] -> [N, 1]
        return self.fc2(self.act(self.fc1(torch.cat([pose, y], dim=1))))


class Networks(nn.Module):
    """The four networks of one model (config.rs Networks)."""

    def __init__(self, cfg: ModelConfig, lstm_impl: str = "torch", fk: PoseFK | None = None):
        super().__init__()
        self.generator = Generator(cfg, lstm_impl, fk)
        self.classifier = Classifier(cfg, lstm_impl)
        self.discriminator = Discriminator(cfg, lstm_impl)
        self.critic = Critic(cfg)


# ----------------------------------------------------------------------------- data


class TrainingSet:
    """Normalised clips and seeded batches (src/train/data.rs)."""

    def __init__(self, clips: list[tuple[int, torch.Tensor]], dim: int, classes: int):
        # clips: (class, raw features [frames, D]); normalised with the per-dimension
        # mean and std over all frames (std floored at 1e-4), in float64 as in Rust.
        allf = torch.cat([f.double() for _, f in clips], dim=0)
        mean = allf.mean(dim=0)
        std = ((allf.square().mean(dim=0) - mean.square()).clamp_min(0).sqrt()).clamp_min(
            1e-4
        )
        self.norm_mean = mean.float()
        self.norm_std = std.float()
        self.dim = dim
        self.classes = classes
        self.clips = [(c, (f - self.norm_mean) / self.norm_std) for c, f in clips]

    def sample_windows(self, batch: int, window: int, gen: torch.Generator):
        """`batch` windows of `window` frames: a random clip, a random start; a clip
        shorter than the window holds its last frame. -> poses [B, T, D], labels [B]."""
        windows, labels = [], []
        for _ in range(batch):
            c, feats = self.clips[int(torch.randint(len(self.clips), (1,), generator=gen))]
            frames = feats.shape[0]
            start = (
                int(torch.randint(frames - window + 1, (1,), generator=gen))
                if frames > window
                else 0
            )
            idx = (torch.arange(window) + start).clamp_max(frames - 1)
            windows.append(feats[idx])
            labels.append(c)
        return torch.stack(windows), torch.tensor(labels)

    def sample_frames(self, n: int, gen: torch.Generator):
        """`n` single frames, each from a random clip at a random time (stage 1)."""
        poses, labels = [], []
        for _ in range(n):
            c, feats = self.clips[int(torch.randint(len(self.clips), (1,), generator=gen))]
            poses.append(feats[int(torch.randint(feats.shape[0], (1,), generator=gen))])
            labels.append(c)
        return torch.stack(poses), torch.tensor(labels)


def hdm05_shaped_set(classes: int = 11, dim: int = 57) -> TrainingSet:
    """benches/model.rs hdm05_shaped_set: 44 synthetic clips of 24..163 frames,
    feature k = sin((k / D) * 0.1 * (1 + class) + (k % D))."""
    clips = []
    for i in range(classes * 4):
        c = i % classes
        frames = 24 + (i * 13) % 140
        t = torch.arange(frames, dtype=torch.float32).unsqueeze(1)
        j = torch.arange(dim, dtype=torch.float32).unsqueeze(0)
        clips.append((c, torch.sin(t * 0.1 * (1 + c) + j)))
    return TrainingSet(clips, dim, classes)


# --------------------------------------------------------------------------- losses


def bce_with_logits(logits: torch.Tensor, target_one: bool) -> torch.Tensor:
    # logits: [N, 1] -> [] (mean sigmoid cross-entropy against a constant target)
    target = torch.ones_like(logits) if target_one else torch.zeros_like(logits)
    return F.binary_cross_entropy_with_logits(logits, target)


def cross_entropy(logits: torch.Tensor, targets: torch.Tensor) -> torch.Tensor:
    # logits, targets (soft or one-hot): [N, K] -> []
    return -(F.log_softmax(logits, dim=1) * targets).sum(dim=1).mean()


def straight_through_label(logits: torch.Tensor, gumbel: torch.Tensor) -> torch.Tensor:
    # logits, gumbel: [B, K] -> one-hot [B, K] carrying softmax(logits + gumbel)'s grad
    soft = F.softmax(logits + gumbel, dim=1)
    hard = F.one_hot(soft.argmax(dim=1), soft.shape[1]).to(soft.dtype)
    return hard + (soft - soft.detach())


# -------------------------------------------------------------------------- trainer


class frozen:
    """Context: the module's parameters take no gradient inside (burn's `no_grad()`
    copy); their own requires_grad flags (nn.LSTM's frozen b_hh stays frozen) come
    back on exit. Gradients still flow through the module to its inputs."""

    def __init__(self, module: nn.Module):
        self.params = [p for p in module.parameters() if p.requires_grad]

    def __enter__(self):
        for p in self.params:
            p.requires_grad_(False)

    def __exit__(self, *exc):
        for p in self.params:
            p.requires_grad_(True)


class Trainer:
    """The networks and one Adam per trained part (src/train/mod.rs Trainer)."""

    def __init__(self, model: ModelConfig, config: TrainConfig, nets: Networks):
        self.model, self.config, self.nets = model, config, nets
        g = nets.generator

        def adam(params, lr):
            return torch.optim.Adam(
                [p for p in params if p.requires_grad],
                lr=lr,
                betas=(config.beta1, config.beta2),
                eps=config.adam_eps,
            )

        self.decoder_optim = adam(g.decoder.parameters(), config.stage1_lr)
        self.critic_optim = adam(nets.critic.parameters(), config.stage1_lr)
        # Stage 2 trains the LSTM and the v head; the decoder is frozen.
        self.generator_optim = adam(
            list(g.lstm.parameters()) + list(g.head.parameters()), config.stage2_lr
        )
        self.classifier_optim = adam(nets.classifier.parameters(), config.stage2_lr)
        self.discriminator_optim = adam(nets.discriminator.parameters(), config.stage2_lr)
        self.decoder_frozen = False
        self.step = 0

    # ---- stage 1 (run once before stage 2, as benches/model.rs does)
    def stage1_iteration(self, data: TrainingSet, gen: torch.Generator) -> dict:
        """`critic_steps` WGAN-GP critic updates, then one decoder update (stage1.rs).
        The penalty uses autograd's double backward, as a PyTorch user writes it (the
        Rust critic has the input gradient in closed form; same value)."""
        cfg, m = self.config, self.model
        dec, critic = self.nets.generator.decoder, self.nets.critic
        dec.train()
        batches = [data.sample_frames(cfg.stage1_batch, gen) for _ in range(cfg.critic_steps)]
        losses = {}
        for poses, labels in batches:
            n = poses.shape[0]
            y = F.one_hot(labels, m.classes).float()  # [n, K]
            h = torch.rand(n, m.latent, generator=gen) * 2 - 1  # [n, L]
            fake = dec(h, y).detach()  # [n, D]
            eps = torch.rand(n, 1, generator=gen)  # [n, 1]
            real_score = critic(poses, y).mean()
            fake_score = critic(fake, y).mean()
            x_hat = (eps * poses + (1 - eps) * fake).requires_grad_(True)
            (grad,) = torch.autograd.grad(critic(x_hat, y).sum(), x_hat, create_graph=True)
            norm = (grad.square().sum(dim=1) + 1e-12).sqrt()  # [n]
            gp = (norm - 1).square().mean() * cfg.gp_lambda
            wasserstein = real_score - fake_score
            loss = gp - wasserstein
            self.critic_optim.zero_grad(set_to_none=True)
            loss.backward()
            self.critic_optim.step()
            losses.update(critic=loss.item(), gp=gp.item(), wasserstein=wasserstein.item())
        labels = batches[0][1]
        n = labels.shape[0]
        y = F.one_hot(labels, m.classes).float()
        h = torch.rand(n, m.latent, generator=gen) * 2 - 1
        with frozen(critic):
            features = dec.forward_features(h, y)  # [n, D] or [n, 3 + 6R]
            if dec.fk is None:
                fake, rotation_norm = features, None
            else:
                # A rotation decoder: FK to positions, and its distance from
                # orthonormal rotations (logged; weighed in by rotation_norm_weight).
                fake, rotation_norm = dec.fk(features), dec.fk.orthonormality(features)
            adversarial = -critic(fake, y).mean()
            loss = adversarial
            if rotation_norm is not None and cfg.rotation_norm_weight > 0:
                loss = adversarial + rotation_norm * cfg.rotation_norm_weight
            self.decoder_optim.zero_grad(set_to_none=True)
            loss.backward()
            self.decoder_optim.step()
        losses["decoder"] = adversarial.item()
        if rotation_norm is not None:
            losses["rotation_norm"] = rotation_norm.item()
        self.step += 1
        return losses

    # ---- stage 2
    def stage2_iteration(self, data: TrainingSet, gen: torch.Generator) -> dict:
        """Draws `stage2_batch` windows of `window` frames and runs stage2_step."""
        poses, labels = data.sample_windows(self.config.stage2_batch, self.config.window, gen)
        return self.stage2_step(poses, labels, gen)

    def stage2_step(
        self, x_real: torch.Tensor, labels: torch.Tensor, gen: torch.Generator
    ) -> dict:
        """One D update (real pairs -> 1, fake pairs -> 0), then `g_steps` updates of G
        (LSTM + head) and C on the same labels, h_0, noise and Gumbel draw, with D a
        constant (stage2.rs stage2_step). x_real: [B, T, D], labels: [B].

        With `rollout` > T (the shipped model): G runs `rollout` frames and each clip is
        cut to a T-frame window at a random start in 0..=rollout-T before decoding
        (Stage2Inputs.run_generator, Generator.forward_windows); with
        `pose_accel_weight` > 0 the poses' second differences are a term too."""
        cfg, m = self.config, self.model
        G, C, D = self.nets.generator, self.nets.classifier, self.nets.discriminator
        batch, frames, _ = x_real.shape
        if not self.decoder_frozen:
            # Frozen decoder: no gradients, BatchNorm on its running statistics.
            G.decoder.requires_grad_(False)
            G.decoder.eval()
            self.decoder_frozen = True

        # One draw of labels, h_0 and noise serves the D step and both G steps.
        fake_labels = torch.randint(m.classes, (batch,), generator=gen)
        y_fake = F.one_hot(fake_labels, m.classes).float()  # [B, K]
        y_true = F.one_hot(labels, m.classes).float()  # [B, K]
        run = max(cfg.rollout, frames)  # frames G runs for
        h0 = torch.rand(batch, m.latent, generator=gen) * 2 - 1  # [B, L]
        xi = torch.randn(batch, run - 1, m.noise, generator=gen)  # [B, run-1, Z]
        u = torch.rand(batch, m.classes, generator=gen) * (1 - 1.1920929e-07) + 1.1920929e-07
        gumbel = -torch.log(-torch.log(u))  # [B, K]
        # Drawn last, and only for rollouts (as Stage2Draw draws them).
        starts = (
            torch.randint(run - frames + 1, (batch,), generator=gen) if run > frames else None
        )  # [B]
        losses = {}

        def run_generator():
            # -> poses [B, T, D], latents [B, T, L], velocities [B, T-1, L]
            if starts is None:
                return G(y_fake, h0, xi)
            return G.forward_windows(y_fake, h0, xi, starts, frames)

        # G's weights move only in the G steps, so the D step's fake clips are those of
        # the first G step: one pass with autograd serves both (as stage2.rs does).
        first_pass = run_generator()  # poses [B, T, D], latents, velocities
        fake = first_pass[0].detach()

        # --- D step
        with torch.no_grad():
            if cfg.pair_real_with_classifier_label:
                y_real = straight_through_label(C(x_real), gumbel)
            else:
                y_real = y_true
        d_loss = bce_with_logits(D(x_real, y_real), True) + bce_with_logits(
            D(fake, y_fake), False
        )
        self.discriminator_optim.zero_grad(set_to_none=True)
        d_loss.backward()
        self.discriminator_optim.step()
        losses["d"] = d_loss.item()

        # --- G and C steps; D is a constant (no parameter gradients, input grads flow).
        with frozen(D):
            for g_step in range(max(cfg.g_steps, 1)):
                poses, latents, velocities = first_pass if g_step == 0 else run_generator()
                g_adv = bce_with_logits(D(poses, y_fake), True)
                real_logits = C(x_real)  # [B, K]
                if cfg.pair_real_with_classifier_label:
                    y_tilde = straight_through_label(real_logits, gumbel)
                    c_adv = bce_with_logits(D(x_real, y_tilde), False)
                else:
                    c_adv = torch.zeros(())
                dx = poses[:, 1:] - poses[:, :-1]  # [B, T-1, D]
                pose_smooth = dx.square().sum() / batch
                pose_accel = None
                if cfg.pose_accel_weight != 0.0 and frames >= 3:
                    ddx = dx[:, 1:] - dx[:, :-1]  # [B, T-2, D]
                    pose_accel = ddx.square().sum() / batch
                latent_smooth = velocities.square().sum() / batch
                latent_box = (latents.abs() - 1.0).clamp_min(0.0).square().sum() / batch
                fake_logits = C(poses)
                cycle = cross_entropy(real_logits, y_true) + cross_entropy(fake_logits, y_fake)
                total = (
                    g_adv
                    + c_adv
                    + pose_smooth * cfg.pose_smooth_weight
                    + latent_smooth * cfg.latent_smooth_weight
                    + latent_box * cfg.latent_box_weight
                    + cycle * cfg.cycle_weight
                )
                if pose_accel is not None:
                    total = total + pose_accel * cfg.pose_accel_weight
                self.generator_optim.zero_grad(set_to_none=True)
                self.classifier_optim.zero_grad(set_to_none=True)
                total.backward()
                self.generator_optim.step()
                self.classifier_optim.step()
                if g_step + 1 == max(cfg.g_steps, 1):
                    losses.update(
                        g_adv=g_adv.item(),
                        c_adv=c_adv.item(),
                        pose_smooth=pose_smooth.item(),
                        latent_smooth=latent_smooth.item(),
                        latent_box=latent_box.item(),
                        cycle=cycle.item(),
                        g_total=total.item(),
                        c_acc=(real_logits.argmax(dim=1) == labels).float().mean().item(),
                    )
                    if pose_accel is not None:
                        losses["pose_accel"] = pose_accel.item()
        self.step += 1
        bad = [k for k, v in losses.items() if not math.isfinite(v)]
        if bad:
            raise FloatingPointError(f"stage2 step {self.step}: loss {bad[0]} not finite")
        return losses


# -------------------------------------------------------------------------- sampler


def interpolate(rows: torch.Tensor, times: list[float], bound: float | None) -> torch.Tensor:
    """sample/mod.rs interpolate, as it is written (the self-test's reference for
    Sampler.interpolation): rows [S, F] at fractional row positions -> [len(times), F]
    on the Catmull-Rom cubic (end rows repeated past the ends), clamped to `bound`; a
    whole-number position gives its row as it is."""
    last = rows.shape[0] - 1
    out = []
    for t in times:
        taps = catmull_rom_taps(t, last)
        if len(taps) == 1:
            out.append(rows[taps[0][0]])
            continue
        v = sum(torch.tensor(w, dtype=torch.float32) * rows[k] for k, w in taps)
        out.append(v if bound is None else v.clamp(-bound, bound))
    return torch.stack(out)


def catmull_rom_taps(t: float, last: int) -> list[tuple[int, float]]:
    """interpolate()'s (row, weight) pairs for fractional row position t over rows
    0..=last: the row itself where t is a whole row (or past the last), else the four
    Catmull-Rom taps around it, end rows repeated past the ends (float64 weights)."""
    at = min(int(math.floor(max(t, 0.0))), last)
    u = min(max(t - at, 0.0), 1.0)
    if u == 0.0 or at == last:
        return [(at, 1.0)]
    u2, u3 = u * u, u * u * u
    weights = (
        (-u3 + 2.0 * u2 - u) / 2.0,
        (3.0 * u3 - 5.0 * u2 + 2.0) / 2.0,
        (-3.0 * u3 + 4.0 * u2 + u) / 2.0,
        (u3 - u2) / 2.0,
    )
    rows = (at - 1, at, at + 1, at + 2)
    return [(min(max(k, 0), last), w) for k, w in zip(rows, weights)]


class Sampler:
    """src/sample.rs Sampler: eval-mode generator, no autograd, path bounded to [-1, 1]."""

    LATENT_BOUND = 1.0
    MIN_FRAMES = 8  # sample/mod.rs MIN_FRAMES
    MAX_FRAMES = 600

    def __init__(
        self,
        generator: Generator,
        norm_mean: torch.Tensor,
        norm_std: torch.Tensor,
        fps: float = 30.0,
    ):
        # norm_mean, norm_std: the position features' normalisation [D]; fps: the
        # model's own rate (the data's).
        self.generator = generator.eval()
        self.cfg = generator.cfg
        self.norm_mean, self.norm_std = norm_mean, norm_std
        self.fps = fps

    def sample(self, mix: list[float], frames: int, seed: int):
        """One clip: mix [K] (normalised to sum 1) -> un-normalised features [T, D] and
        the latent path [T, L]. h_0 ~ U(-1, 1)^L and the noise from a seeded RNG."""
        total = sum(mix)
        y = torch.tensor([[w / total for w in mix]])  # [1, K]
        gen = torch.Generator().manual_seed(seed)
        h0 = torch.rand(1, self.cfg.latent, generator=gen) * 2 - 1  # [1, L]
        xi = torch.randn(1, frames - 1, self.cfg.noise, generator=gen)  # [1, T-1, Z]
        with torch.inference_mode():
            poses, latents, _ = self.generator(y, h0, xi, bound=self.LATENT_BOUND)
            features = poses[0] * self.norm_std + self.norm_mean  # [T, D]
        # Copied out of the graph-free tensors, as Rust copies into Vec<f32>.
        return features.clone(), latents[0].clone()

    def span(self, frames: int, fps: float) -> int:
        """sample/mod.rs span: the model frames `frames` frames at `fps` span (64 at
        30 fps from 15: 33, times 0, 0.5, .., 31.5 and the row after the last)."""
        step = self.fps / fps
        span = max(math.ceil((max(frames, 1) - 1) * step - 1e-9) + 1, self.MIN_FRAMES)
        if span > self.MAX_FRAMES:
            raise ValueError(f"{frames} frames at {fps} fps span {span} model frames")
        return span

    def interpolation(self, frames: int, fps: float, span: int) -> torch.Tensor:
        """interpolate()'s weights as a matrix [frames, span] (4 taps a row, one where
        the time is a whole row), made once per (frames, fps): output frame i at time
        i * step model frames, on the Catmull-Rom cubic through the span's rows, end
        rows repeated past the ends. Weights in float64 as Rust's, then f32."""
        key = ("interp", self.fps, frames, fps, span)
        if key not in _CACHE:
            step = self.fps / fps
            w = torch.zeros(frames, span, dtype=torch.float64)
            for i in range(frames):
                for k, tap in catmull_rom_taps(i * step, span - 1):
                    w[i, k] += tap
            _CACHE[key] = w.float()
        return _CACHE[key]

    def kinematics(self, decoded: torch.Tensor):
        """inference/mod.rs kinematics: the decoder's output [N, 3 + 6R] (or [N, D])
        -> normalised poses [N, D] and, for a rotation decoder, the clip's rotation
        features [N, 3 + 6R] (output_rotations: un-normalised, leaves at the mean, end
        joints swung), the poses posed from those."""
        fk = self.generator.decoder.fk
        if fk is None:
            return decoded, None
        rotations = fk.output_rotations(decoded)
        return fk.positions_of(rotations), rotations

    def sample_at(
        self,
        mix: list[float],
        frames: int,
        fps: float,
        seed: int,
        decode_span: bool = False,
    ):
        """sample/mod.rs Sampler.sample_at: one clip of `frames` frames at `fps` from
        the model's own rate. The generator runs `span` model frames (the bounded,
        leaky path through the low-pass, as InferenceGenerator.generate), the path is
        read at t_i = i * step on the cubic (clamped to the bound), the decoder and
        kinematics decode every output frame, the poses are un-normalised and the
        root's travel in both feature sets scaled by step (at_rate).

        decode_span: also decode the span's own frames (poses and rotations), which
        Rust's sample_at computed (sample_batch_normalised -> generate) and threw
        away until session 19. -> features [frames, D], latent [frames, L], rotations [frames, 3 + 6R]
        (None for a position decoder)."""
        if fps == self.fps:
            features, latent = self.sample(mix, frames, seed)
            return features, latent, None
        step = self.fps / fps
        span = self.span(frames, fps)
        total = sum(mix)
        y = torch.tensor([[w / total for w in mix]])  # [1, K]
        gen = torch.Generator().manual_seed(seed)
        h0 = torch.rand(1, self.cfg.latent, generator=gen) * 2 - 1  # [1, L]
        warmup = self.cfg.lstm_warmup
        xi = torch.randn(1, warmup + span - 1, self.cfg.noise, generator=gen)  # [1, W+S-1, Z]
        g, bound = self.generator, self.LATENT_BOUND
        with torch.inference_mode():
            path, _ = g.latent_path(y, h0, xi, bound, warmup)  # [1, S, L]
            if self.cfg.latent_smoothing > 0.0:
                path = g.smoothed(path)
            if decode_span:
                self.kinematics(g.decoder.forward_features(path[0], y.expand(span, -1)))
            weights = self.interpolation(frames, fps, span)  # [frames, S]
            latent = (weights @ path[0]).clamp_(-bound, bound)  # [frames, L]
            decoded = g.decoder.forward_features(latent, y.expand(frames, -1))
            poses, rotations = self.kinematics(decoded)  # [frames, D], [frames, 3 + 6R]
            features = poses * self.norm_std + self.norm_mean  # [frames, D]
            travel = slice(TRAVEL[0], TRAVEL[-1] + 1)
            features[:, travel] *= step
            if rotations is not None:
                rotations[:, travel] *= step
        # Copied out of the graph-free tensors, as Rust copies into Vec<f32>.
        rotations = None if rotations is None else rotations.clone()
        return features.clone(), latent.clone(), rotations


# ------------------------------------------------------------------- counting helpers


def count_params(module: nn.Module, trainable_only: bool = False) -> int:
    return sum(p.numel() for p in module.parameters() if p.requires_grad or not trainable_only)


def rust_param_counts(cfg: ModelConfig) -> dict:
    """The Rust model's parameter counts, by hand from the sizes and the code.

    Lstm(F, H): input Linear F -> 4H with bias, recurrent H -> 4H without.
    BatchNorm: gamma and beta are parameters; running mean/var are state, not counted.
    """

    def lstm(f, h):
        return f * 4 * h + 4 * h + h * 4 * h

    def linear(i, o):
        return i * o + o

    K, D, L, Z = cfg.classes, cfg.pose_dim, cfg.latent, cfg.noise
    H, S, HH = cfg.generator_hidden, cfg.sequence_hidden, cfg.head_hidden
    g_lstm = lstm(Z + K, H)
    g_head = linear(H, L)
    # The decoder's last layer outputs D, or a rotation decoder's 3 + 6R features (its
    # forward kinematics has no parameters).
    decoder = linear(L + K, cfg.decoder_hidden) + 2 * cfg.decoder_hidden + linear(
        cfg.decoder_hidden, cfg.decoder_dim
    )
    seq = lambda f, out: 2 * lstm(f, S) + linear(2 * S, HH) + linear(HH, out)  # noqa: E731
    return {
        "generator_lstm": g_lstm,
        "generator_head": g_head,
        "generator_decoder": decoder,
        "generator": g_lstm + g_head + decoder,
        "classifier": seq(2 * D, K),
        "discriminator": seq(2 * D + K, 1),
        "critic": linear(D + K, cfg.critic_hidden) + linear(cfg.critic_hidden, 1),
    }


def torch_param_counts(nets: Networks) -> dict:
    """The same counts from the PyTorch modules, less nn.LSTM's frozen b_hh."""

    def rust_equiv(m):
        return count_params(m) - frozen_lstm_params(m)

    g = nets.generator
    return {
        "generator_lstm": rust_equiv(g.lstm),
        "generator_head": count_params(g.head),
        "generator_decoder": count_params(g.decoder),
        "generator": rust_equiv(g),
        "classifier": rust_equiv(nets.classifier),
        "discriminator": rust_equiv(nets.discriminator),
        "critic": count_params(nets.critic),
    }


def generation_flops(
    cfg: ModelConfig, frames: int = 64, batch: int = 1, decoded: int | None = None
) -> dict:
    """FLOPs (2 x multiply-adds) of the matmuls of one generation of `frames` frames:
    T-1 LSTM steps (input and recurrent projections), the head on T-1 outputs, and the
    decoder's two layers on `decoded` frames (default T; a clip at another rate decodes
    its output frames, not the model's). Elementwise work (gates, BatchNorm, clamps,
    forward kinematics) is counted apart or not at all."""
    steps = frames - 1
    decoded = frames if decoded is None else decoded
    H, K, Z, L = cfg.generator_hidden, cfg.classes, cfg.noise, cfg.latent
    lstm_input = 2 * batch * steps * (Z + K) * 4 * H
    lstm_recurrent = 2 * batch * steps * H * 4 * H
    head = 2 * batch * steps * H * L
    dec1 = 2 * batch * decoded * (L + K) * cfg.decoder_hidden
    dec2 = 2 * batch * decoded * cfg.decoder_hidden * cfg.decoder_dim
    matmul = lstm_input + lstm_recurrent + head + dec1 + dec2
    # ~ per LSTM step: 4H gate adds + 3H sigmoid + 2H tanh + 3H mul + H add;
    # decoder: bias adds, BatchNorm (2 ops) and ReLU per hidden unit.
    elementwise = batch * steps * 13 * H + batch * decoded * (4 * cfg.decoder_hidden)
    return {
        "lstm_input": lstm_input,
        "lstm_recurrent": lstm_recurrent,
        "head": head,
        "decoder_fc1": dec1,
        "decoder_fc2": dec2,
        "matmul_total": matmul,
        "elementwise_approx": elementwise,
    }


# ------------------------------------------------------------------------ self-test


def _unchanged(before: list[torch.Tensor], module: nn.Module) -> bool:
    """Whether `module`'s parameters still equal the copies `before` (self-tests)."""
    return all(torch.equal(a, b) for a, b in zip(before, module.parameters()))


def _self_test() -> None:
    # A check, not a timing: one thread leaves the other core to whatever else runs.
    torch.set_num_threads(1)
    torch.manual_seed(0)
    cfg = ModelConfig()
    want = rust_param_counts(cfg)
    for impl in ("torch", "fused"):
        got = torch_param_counts(Networks(cfg, impl))
        assert got == want, (impl, got, want)
    print("parameter counts match the Rust model:", want)

    # nn.LSTM (with the frozen zero b_hh) computes exactly FusedLSTM's function.
    fused, tl = FusedLSTM(75, 32), TorchLSTM(75, 32, bidirectional=True)
    back = FusedLSTM(75, 32)
    with torch.no_grad():
        tl.lstm.weight_ih_l0.copy_(fused.input.weight)
        tl.lstm.bias_ih_l0.copy_(fused.input.bias)
        tl.lstm.weight_hh_l0.copy_(fused.recurrent.weight)
        tl.lstm.weight_ih_l0_reverse.copy_(back.input.weight)
        tl.lstm.bias_ih_l0_reverse.copy_(back.input.bias)
        tl.lstm.weight_hh_l0_reverse.copy_(back.recurrent.weight)
    x = torch.randn(3, 9, 75)
    ref = torch.cat([fused(x), back(x, reverse=True)], dim=2)
    diff = (tl(x) - ref).abs().max().item()
    assert diff < 1e-5, diff
    print(f"torch.nn.LSTM == FusedLSTM (bidirectional): max |diff| {diff:.2e}")

    data = hdm05_shaped_set(cfg.classes, cfg.pose_dim)
    gen = torch.Generator().manual_seed(0)
    for impl in ("torch", "fused"):
        torch.manual_seed(0)
        nets = Networks(cfg, impl)
        trainer = Trainer(cfg, TrainConfig(), nets)
        trainer.stage1_iteration(data, gen)
        dec_before = [p.clone() for p in nets.generator.decoder.parameters()]
        d_before = [p.clone() for p in nets.discriminator.parameters()]
        losses = trainer.stage2_iteration(data, gen)
        assert _unchanged(dec_before, nets.generator.decoder), "the decoder must stay frozen"
        assert not _unchanged(d_before, nets.discriminator), "D must train"
        assert count_params(nets.discriminator, trainable_only=True) == want["discriminator"]
        print(impl, "stage-2 losses:", {k: round(v, 4) for k, v in losses.items()})
        sampler = Sampler(nets.generator, data.norm_mean, data.norm_std)
        feats, lat = sampler.sample([0.5, 0, 0, 0.5] + [0] * 7, 64, seed=1)
        assert feats.shape == (64, cfg.pose_dim) and lat.shape == (64, cfg.latent)
        assert abs(lat).max() <= 1.0
    print("generation FLOPs (64 frames, batch 1):", generation_flops(cfg))
    _self_test_shipped()


def _shipped_fixture():
    """The shipped model's configs, its FK and a 51-D synthetic set."""
    header = read_checkpoint_header(shipped_checkpoint())
    cfg, tcfg = shipped_configs(header)
    fk = PoseFK.from_header(header)
    return header, cfg, tcfg, fk, hdm05_shaped_set(cfg.classes, cfg.pose_dim)


def _self_test_shipped() -> None:
    header, cfg, tcfg, fk, data = _shipped_fixture()
    assert (cfg.rotations, cfg.rotation_dim, cfg.pose_dim) == (True, fk.rotation_dim, 51)
    assert (tcfg.window, tcfg.rollout) == (32, 96), (tcfg.window, tcfg.rollout)
    print(
        f"shipped model: D {cfg.pose_dim}, rotation features {cfg.rotation_dim} "
        f"({fk.joints} joints), leak {cfg.latent_leak}, smoothing {cfg.latent_smoothing}, "
        f"window {tcfg.window}, rollout {tcfg.rollout}, end joints {fk.end_joints}"
    )
    want = rust_param_counts(cfg)
    for impl in ("torch", "fused"):
        got = torch_param_counts(Networks(cfg, impl, fk))
        assert got == want, (impl, got, want)
    print("shipped parameter counts match the Rust model:", want)

    # FK is rigid: every bone keeps its rest length, whatever the rotations.
    gen = torch.Generator().manual_seed(2)
    r = torch.randn(256, cfg.rotation_dim, generator=gen) * 3  # normalised features
    raw = r * fk.rot_std + fk.rot_mean
    pos = fk.joint_positions(raw)  # [N, R, 3] in level order
    at = {j: i for i, j in enumerate(fk.order)}
    lengths = torch.stack(
        [(pos[:, at[j]] - pos[:, at[fk.parents[j]]]).norm(dim=1) for j in range(1, fk.joints)],
        dim=1,
    )  # [N, R-1]
    rest = fk.offsets[1:].norm(dim=1)
    off = (lengths - rest).abs().max().item()
    assert off < 1e-5, off
    # Identity rotations give the rest pose: each joint its parent plus its offset.
    identity = fk.rot_mean.clone()
    identity[ROOT_VALUES:] = torch.tensor([1.0, 0, 0, 0, 1, 0]).repeat(fk.joints)
    rest_pos = [torch.zeros(3)]
    for j in range(1, fk.joints):
        rest_pos.append(rest_pos[fk.parents[j]] + fk.offsets[j])
    got = fk.joint_positions(identity[None])[0]  # [R, 3]
    rest_off = max((got[at[j]] - rest_pos[j]).abs().max().item() for j in range(fk.joints))
    assert rest_off < 1e-6, rest_off
    # The batched walk is forward_generic's joint-by-joint one; gradients are finite.
    x = r.clone().requires_grad_(True)
    a, b = fk(x), fk.forward_steps(r)
    diff = (a - b).abs().max().item()
    assert a.shape == (256, cfg.pose_dim) and diff < 1e-4, diff
    a.square().sum().backward()
    assert torch.isfinite(x.grad).all()
    # The sampler's end-joint swing moves no position (fk.rs tests).
    moved = (fk.positions_of(fk.output_rotations(r)) - fk(r)).abs().max().item()
    assert moved < 1e-3, moved
    print(
        f"FK: bone lengths = rest offsets (max |diff| {off:.1e} m), batched == "
        f"joint by joint ({diff:.1e}), output_rotations keeps positions ({moved:.1e})"
    )

    # The products that replace step-by-step loops compute the loops' values.
    torch.manual_seed(0)
    g = Generator(cfg, "torch", fk)
    v = torch.rand(3, 40, cfg.latent) - 0.5
    lat = torch.rand(3, 41, cfg.latent) * 2 - 1
    decay, start = _decay_matrix(1.0 - cfg.latent_leak, 40)
    h = [lat[:, :1]]
    for t in range(40):
        h.append(h[t] * (1.0 - cfg.latent_leak) + v[:, t : t + 1])
    leak_diff = (torch.cat([lat[:, :1], decay @ v + lat[:, :1] * start], 1) - torch.cat(h, 1))
    s = lat
    for _ in range(2):
        rows = [s[:, :1]]
        for t in range(1, s.shape[1]):
            rows.append(rows[-1] * cfg.latent_smoothing + s[:, t : t + 1] * (1 - cfg.latent_smoothing))
        s = torch.cat(rows, 1)
    smooth_diff = (g.smoothed(lat) - s).abs().max().item()
    sampler = Sampler(g, fk.pos_mean, fk.pos_std, fps=header["data"]["fps"])
    span = sampler.span(64, 30.0)
    times = [i * sampler.fps / 30.0 for i in range(64)]
    interp_diff = (
        (sampler.interpolation(64, 30.0, span) @ lat[0, :span]).clamp(-1, 1)
        - interpolate(lat[0, :span], times, 1.0)
    ).abs().max().item()
    assert max(leak_diff.abs().max().item(), smooth_diff, interp_diff) < 1e-5
    print(
        f"leaky path, low-pass, cubic as products == their loops (max |diff| "
        f"{leak_diff.abs().max().item():.1e}, {smooth_diff:.1e}, {interp_diff:.1e})"
    )

    gen = torch.Generator().manual_seed(0)
    for impl in ("torch", "fused"):
        torch.manual_seed(0)
        nets = Networks(cfg, impl, fk)
        trainer = Trainer(cfg, tcfg, nets)
        s1 = trainer.stage1_iteration(data, gen)
        dec_before = [p.clone() for p in nets.generator.decoder.parameters()]
        g_before = [p.clone() for p in nets.generator.lstm.parameters()]
        d_before = [p.clone() for p in nets.discriminator.parameters()]
        losses = trainer.stage2_iteration(data, gen)
        assert _unchanged(dec_before, nets.generator.decoder), "the decoder must stay frozen"
        for name, before, module in (
            ("D", d_before, nets.discriminator),
            ("G's LSTM", g_before, nets.generator.lstm),
        ):
            assert not _unchanged(before, module), f"{name} must train"
        assert "pose_accel" in losses and "rotation_norm" in s1
        print(impl, "shipped stage-2 losses:", {k: round(v, 4) for k, v in losses.items()})
        sampler = Sampler(nets.generator, fk.pos_mean, fk.pos_std, fps=header["data"]["fps"])
        mix = [0.5, 0, 0, 0.5] + [0] * (cfg.classes - 4)
        feats, lat, rot = sampler.sample_at(mix, 64, 30.0, seed=1)
        assert feats.shape == (64, cfg.pose_dim) and lat.shape == (64, cfg.latent)
        assert rot.shape == (64, cfg.rotation_dim)
        assert torch.isfinite(feats).all() and abs(lat).max() <= 1.0
        # The clip's poses are its rotations' poses (travel rescaled in both).
        again = fk.positions_of(rot) * fk.pos_std + fk.pos_mean
        assert (again[:, 3:] - feats[:, 3:]).abs().max() < 1e-3
        feats2, _, _ = sampler.sample_at(mix, 64, 30.0, seed=1, decode_span=True)
        assert torch.equal(feats, feats2)
    print(
        f"64 frames at 30 fps from the {header['data']['fps']:g} fps model: span {span} "
        f"model frames, features {tuple(feats.shape)}, rotations {tuple(rot.shape)}"
    )
    print(
        "generation FLOPs (64 frames at 30 fps, batch 1):",
        generation_flops(cfg, frames=span, decoded=64),
    )


if __name__ == "__main__":
    _self_test()
