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

Shapes: B batch, T frames, D pose features, K classes, L latent, Z noise, H LSTM units.

`python motion_gan.py` runs self-checks (parameter counts against the hand-computed
Rust counts, the two LSTM implementations against each other, one finite iteration).
"""

from __future__ import annotations

import math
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
    frames (generator.rs FrameDecoder). BatchNorm eps 1e-5, momentum 0.1 (burn's)."""

    def __init__(self, cfg: ModelConfig):
        super().__init__()
        self.fc1 = _dense(cfg.latent + cfg.classes, cfg.decoder_hidden)
        self.norm = nn.BatchNorm1d(cfg.decoder_hidden, eps=1e-5, momentum=0.1)
        self.act = nn.ReLU()
        self.fc2 = _dense(cfg.decoder_hidden, cfg.pose_dim)

    def forward(self, h: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
        # h: [N, L], y: [N, K] -> poses [N, D]
        x = self.fc1(torch.cat([h, y], dim=1))  # [N, hidden]
        return self.fc2(self.act(self.norm(x)))  # [N, D]


class Generator(nn.Module):
    """G = SLTC (LSTM over [xi_t, y] + v head) and GSDC (frame decoder)."""

    def __init__(self, cfg: ModelConfig, lstm_impl: str = "torch"):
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
        self.decoder = FrameDecoder(cfg)

    def forward(
        self,
        y: torch.Tensor,
        h0: torch.Tensor,
        noise: torch.Tensor,
        bound: float | None = None,
    ):
        # y: [B, K], h0: [B, L], noise: [B, T-1, Z]
        # -> poses [B, T, D], latents [B, T, L], velocities [B, T-1, L]
        batch, steps, _ = noise.shape
        classes = y.shape[1]
        y_steps = y.unsqueeze(1).expand(batch, steps, classes)  # [B, T-1, K]
        out = self.lstm(torch.cat([noise, y_steps], dim=2))  # [B, T-1, H]
        step = self.head(out)  # [B, T-1, L]
        h0_3 = h0.unsqueeze(1)  # [B, 1, L]
        if self.cfg.residual:
            v = step.clamp(-self.cfg.v_clip, self.cfg.v_clip)  # [B, T-1, L]
            if bound is not None:
                # forward_bounded: h_{t+1} = clamp(h_t + v_t, -b, b), step by step.
                path = [h0_3.clamp(-bound, bound)]
                for t in range(steps):
                    path.append((path[t] + v[:, t : t + 1]).clamp(-bound, bound))
                latents = torch.cat(path, dim=1)  # [B, T, L]
                velocities = latents[:, 1:] - latents[:, :-1]  # [B, T-1, L]
            else:
                # h_{t+1} = h_t + v_t: h_0 plus the running sum of the steps.
                latents = torch.cat([h0_3, h0_3 + v.cumsum(dim=1)], dim=1)  # [B, T, L]
                velocities = v
        else:
            latents = torch.cat([h0_3, step], dim=1)
            velocities = latents[:, 1:] - latents[:, :-1]
        frames = steps + 1
        # The decoder sees every frame of every clip as one batch: [B*T, L] -> [B*T, D].
        flat_h = latents.reshape(batch * frames, self.cfg.latent)
        flat_y = y.unsqueeze(1).expand(batch, frames, classes).reshape(-1, classes)
        poses = self.decoder(flat_h, flat_y).reshape(batch, frames, -1)  # [B, T, D]
        return poses, latents, velocities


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

    def __init__(self, cfg: ModelConfig, lstm_impl: str = "torch"):
        super().__init__()
        self.generator = Generator(cfg, lstm_impl)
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
            loss = -critic(dec(h, y), y).mean()
            self.decoder_optim.zero_grad(set_to_none=True)
            loss.backward()
            self.decoder_optim.step()
        losses["decoder"] = loss.item()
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
        constant (stage2.rs stage2_step). x_real: [B, T, D], labels: [B]."""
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
        h0 = torch.rand(batch, m.latent, generator=gen) * 2 - 1  # [B, L]
        xi = torch.randn(batch, frames - 1, m.noise, generator=gen)  # [B, T-1, Z]
        u = torch.rand(batch, m.classes, generator=gen) * (1 - 1.1920929e-07) + 1.1920929e-07
        gumbel = -torch.log(-torch.log(u))  # [B, K]
        losses = {}

        # G's weights move only in the G steps, so the D step's fake clips are those of
        # the first G step: one pass with autograd serves both (as stage2.rs does).
        first_pass = G(y_fake, h0, xi)  # poses [B, T, D], latents, velocities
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
                poses, latents, velocities = first_pass if g_step == 0 else G(y_fake, h0, xi)
                g_adv = bce_with_logits(D(poses, y_fake), True)
                real_logits = C(x_real)  # [B, K]
                if cfg.pair_real_with_classifier_label:
                    y_tilde = straight_through_label(real_logits, gumbel)
                    c_adv = bce_with_logits(D(x_real, y_tilde), False)
                else:
                    c_adv = torch.zeros(())
                dx = poses[:, 1:] - poses[:, :-1]  # [B, T-1, D]
                pose_smooth = dx.square().sum() / batch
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
        self.step += 1
        bad = [k for k, v in losses.items() if not math.isfinite(v)]
        if bad:
            raise FloatingPointError(f"stage2 step {self.step}: loss {bad[0]} not finite")
        return losses


# -------------------------------------------------------------------------- sampler


class Sampler:
    """src/sample.rs Sampler: eval-mode generator, no autograd, path bounded to [-1, 1]."""

    LATENT_BOUND = 1.0

    def __init__(self, generator: Generator, norm_mean: torch.Tensor, norm_std: torch.Tensor):
        self.generator = generator.eval()
        self.cfg = generator.cfg
        self.norm_mean, self.norm_std = norm_mean, norm_std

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
    decoder = linear(L + K, cfg.decoder_hidden) + 2 * cfg.decoder_hidden + linear(
        cfg.decoder_hidden, D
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


def generation_flops(cfg: ModelConfig, frames: int = 64, batch: int = 1) -> dict:
    """FLOPs (2 x multiply-adds) of the matmuls of one generation of `frames` frames:
    T-1 LSTM steps (input and recurrent projections), the head on T-1 outputs, and the
    decoder's two layers on T frames. Elementwise work (gates, BatchNorm, clamps) is
    counted apart."""
    steps = frames - 1
    H, K, Z, L = cfg.generator_hidden, cfg.classes, cfg.noise, cfg.latent
    lstm_input = 2 * batch * steps * (Z + K) * 4 * H
    lstm_recurrent = 2 * batch * steps * H * 4 * H
    head = 2 * batch * steps * H * L
    dec1 = 2 * batch * frames * (L + K) * cfg.decoder_hidden
    dec2 = 2 * batch * frames * cfg.decoder_hidden * cfg.pose_dim
    matmul = lstm_input + lstm_recurrent + head + dec1 + dec2
    # ~ per LSTM step: 4H gate adds + 3H sigmoid + 2H tanh + 3H mul + H add;
    # decoder: bias adds, BatchNorm (2 ops) and ReLU per hidden unit.
    elementwise = batch * steps * 13 * H + batch * frames * (4 * cfg.decoder_hidden)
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


def _self_test() -> None:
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
        assert all(
            torch.equal(a, b) for a, b in zip(dec_before, nets.generator.decoder.parameters())
        ), "the decoder must stay frozen"
        assert not all(
            torch.equal(a, b) for a, b in zip(d_before, nets.discriminator.parameters())
        ), "D must train"
        assert count_params(nets.discriminator, trainable_only=True) == want["discriminator"]
        print(impl, "stage-2 losses:", {k: round(v, 4) for k, v in losses.items()})
        sampler = Sampler(nets.generator, data.norm_mean, data.norm_std)
        feats, lat = sampler.sample([0.5, 0, 0, 0.5] + [0] * 7, 64, seed=1)
        assert feats.shape == (64, cfg.pose_dim) and lat.shape == (64, cfg.latent)
        assert abs(lat).max() <= 1.0
    print("generation FLOPs (64 frames, batch 1):", generation_flops(cfg))


if __name__ == "__main__":
    _self_test()
