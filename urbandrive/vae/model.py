"""The paper's VAE: four stride-2 conv layers (32, 64, 128, 256), 64-d latent, mirrored
transposed-conv decoder. Works for any frame size of at least 46 px a side (smaller
frames are padded).

A town encoder is the same VAE with heads that learn what driving needs (issue: an
encoder that carries the road): the decoder's last layer also gives the semantic pass's
class logits and its depth, and a linear head on the latent mean gives the per-frame
affordances. The encoder, and so the latent an agent sees and its cost, is the paper's.

Checkpoints are one ``.pt`` file holding plain tensors and a JSON string (constructor
arguments, the camera config of the frames, training summary), loaded with
``torch.load(weights_only=True)`` so that a file can never run code.
"""

from __future__ import annotations

import contextlib
import json
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from urbandrive.errors import CheckpointError, InputNotFoundError
from urbandrive.io import atomic_write

CHECKPOINT_FORMAT = "urbandrive-vae/1"
CHANNELS = (32, 64, 128, 256)
KERNEL, STRIDE = 4, 2
MIN_SIZE = 46  # [px] smallest side the four valid convolutions can take; smaller is padded


def conv_sizes(size: int) -> list[int]:
    """Side lengths through the encoder, input first: s' = (s - 4) // 2 + 1."""
    sizes = [max(size, MIN_SIZE)]
    for _ in CHANNELS:
        sizes.append((sizes[-1] - KERNEL) // STRIDE + 1)
    return sizes


class VAE(nn.Module):
    """World-Models-style convolutional VAE on RGB frames, (N, 3, H, W) floats in [0, 1].

    Encoder: 4 x (Conv2d k4 s2, ReLU) with 32/64/128/256 channels, then linear heads for
    mu and log sigma^2. Decoder: linear, then transposed convolutions that mirror the
    encoder's sizes exactly, sigmoid output. Any frame size works.
    """

    def __init__(self, height: int = 64, width: int = 64, latent_dim: int = 64,
                 kl_tolerance: float = 0.5, classes: int = 0, depth: bool = False,
                 affordances: int = 0) -> None:
        super().__init__()
        self.kwargs = {"height": height, "width": width, "latent_dim": latent_dim,
                       "kl_tolerance": kl_tolerance}
        if classes or depth or affordances:  # a town encoder's heads (module docstring)
            self.kwargs.update(classes=classes, depth=depth, affordances=affordances)
        self.classes, self.depth, self.affordances = classes, bool(depth), affordances
        self.height, self.width, self.latent_dim = height, width, latent_dim
        self.kl_tolerance = kl_tolerance  # free nats per latent dimension
        rows, cols = conv_sizes(height), conv_sizes(width)
        self.padded = (rows[0], cols[0])
        self.grid = (rows[-1], cols[-1])
        layers, previous = [], 3
        for channels in CHANNELS:
            layers += [nn.Conv2d(previous, channels, KERNEL, stride=STRIDE), nn.ReLU()]
            previous = channels
        self.encoder = nn.Sequential(*layers, nn.Flatten())
        flat = CHANNELS[-1] * self.grid[0] * self.grid[1]
        self.fc_mu = nn.Linear(flat, latent_dim)
        self.fc_logvar = nn.Linear(flat, latent_dim)
        self.fc_decode = nn.Linear(latent_dim, flat)
        self.decoder = nn.Sequential(*self._decoder_layers(rows, cols,
                                                           3 + classes + int(depth)))
        self.fc_affordances = nn.Linear(latent_dim, affordances) if affordances else None
        # per-pixel output bias (logits); set to the mean training frame before training so
        # the decoder only has to learn deviations from it (see init_output_bias)
        self.output_bias = nn.Parameter(torch.zeros(3, self.padded[0], self.padded[1]))

    @staticmethod
    def _decoder_layers(rows: list[int], cols: list[int], out: int = 3) -> list[nn.Module]:
        layers: list[nn.Module] = []
        outs = (*CHANNELS[-2::-1], out)
        for i, (channels_in, channels_out) in enumerate(zip(CHANNELS[::-1], outs,
                                                            strict=True)):
            target = len(CHANNELS) - 1 - i  # the encoder size this layer restores
            extra = ((rows[target] - KERNEL) % STRIDE, (cols[target] - KERNEL) % STRIDE)
            layers += [nn.ConvTranspose2d(channels_in, channels_out, KERNEL, stride=STRIDE,
                                          output_padding=extra), nn.ReLU()]
        return layers[:-1]  # logits; decode() adds the output bias, then the sigmoid

    def _pad(self, x: torch.Tensor) -> torch.Tensor:
        pad_h, pad_w = self.padded[0] - x.shape[-2], self.padded[1] - x.shape[-1]
        return F.pad(x, (0, pad_w, 0, pad_h), mode="replicate") if pad_h or pad_w else x

    def encode(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(mu, log variance) of q(z | x)."""
        features = self.encoder(self._pad(x))
        return self.fc_mu(features), self.fc_logvar(features)

    def decode(self, z: torch.Tensor) -> torch.Tensor:
        """The RGB frame (N, 3, H, W) in [0, 1]."""
        return self.decode_all(z)[0]

    def decode_all(self, z: torch.Tensor
                   ) -> tuple[torch.Tensor, torch.Tensor | None, torch.Tensor | None]:
        """(RGB in [0, 1], class logits (N, classes, H, W) or None, depth (N, H, W) over
        DEPTH_SCALE or None)."""
        grid = self.fc_decode(z).view(-1, CHANNELS[-1], *self.grid)
        out = self.decoder(grid)[..., : self.height, : self.width]
        rgb = torch.sigmoid(out[:, :3] + self.output_bias[:, : self.height, : self.width])
        classes = out[:, 3:3 + self.classes] if self.classes else None
        depth = torch.sigmoid(out[:, 3 + self.classes]) if self.depth else None
        return rgb, classes, depth

    @torch.no_grad()
    def init_output_bias(self, mean_frame: torch.Tensor) -> None:
        """Start the decoder at the mean frame ((3, H, W) in [0, 1]) instead of grey."""
        logits = torch.logit(mean_frame.clamp(0.01, 0.99))
        self.output_bias.zero_()
        self.output_bias[:, : self.height, : self.width] = logits

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        mu, logvar = self.encode(x)
        z = mu + torch.randn_like(mu) * torch.exp(0.5 * logvar)  # reparameterisation
        return self.decode(z), mu, logvar

    def loss(self, x: torch.Tensor, pixel_weights: torch.Tensor | None = None,
             targets: TownTargets | None = None
             ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """(total, reconstruction, KL), each a batch mean of per-image sums. The KL term
        counts only above ``kl_tolerance * latent_dim`` (World-Models style).
        ``pixel_weights`` (N, 1, H, W) scale each pixel's squared error (1 = the paper's).
        ``targets``: a town encoder's class, depth and affordance terms join the
        reconstruction, each with its weight (:class:`TownTargets`)."""
        mu, logvar = self.encode(x)
        z = mu + torch.randn_like(mu) * torch.exp(0.5 * logvar)  # reparameterisation
        reconstruction, class_logits, depth = self.decode_all(z)
        squared = F.mse_loss(reconstruction, x, reduction="none")
        if pixel_weights is not None:
            squared = squared * pixel_weights
        recon = squared.sum(dim=(1, 2, 3)).mean()
        if targets is not None:
            recon = recon + targets.loss(self, mu, class_logits, depth)
        kl = (-0.5 * (1 + logvar - mu.pow(2) - logvar.exp()).sum(dim=1)).mean()
        floor = torch.tensor(self.kl_tolerance * self.latent_dim, device=x.device)
        return recon + torch.maximum(kl, floor), recon, kl


DEPTH_SCALE = 100.0  # [m] a town encoder's depth head predicts depth over this


class TownTargets:
    """What a town encoder learns beside the RGB frame, for one batch: the semantic
    pass's classes ((N, H, W) int64) by per-class weighted cross-entropy, its depth
    ((N, H, W) [m]) by squared error over DEPTH_SCALE, and the affordances ((N, A),
    scaled as the ``affordances`` extra) by squared error from a linear head on the
    latent mean, each a per-image sum times its weight."""

    def __init__(self, classes: torch.Tensor | None, depth: torch.Tensor | None,
                 affordances: torch.Tensor | None, class_weights: torch.Tensor | None,
                 weights: tuple[float, float, float]) -> None:
        self.classes, self.depth, self.affordances = classes, depth, affordances
        self.class_weights = class_weights
        self.weights = weights  # classes, depth, affordances

    def loss(self, model: VAE, mu: torch.Tensor, class_logits: torch.Tensor | None,
             depth: torch.Tensor | None) -> torch.Tensor:
        w_classes, w_depth, w_affordances = self.weights
        total = mu.new_zeros(())
        if class_logits is not None and self.classes is not None and w_classes:
            ce = F.cross_entropy(class_logits, self.classes, weight=self.class_weights,
                                 reduction="none")
            total = total + w_classes * ce.sum(dim=(1, 2)).mean()
        if depth is not None and self.depth is not None and w_depth:
            error = (depth - self.depth / DEPTH_SCALE) ** 2
            total = total + w_depth * error.sum(dim=(1, 2)).mean()
        if model.fc_affordances is not None and self.affordances is not None and w_affordances:
            error = (model.fc_affordances(mu) - self.affordances) ** 2
            total = total + w_affordances * error.sum(dim=1).mean()
        return total


def frames_to_tensor(frames: np.ndarray | torch.Tensor) -> torch.Tensor:
    """uint8 (N, H, W, 3) -> float (N, 3, H, W) in [0, 1], channels-last in memory."""
    tensor = torch.as_tensor(frames)
    return tensor.permute(0, 3, 1, 2).float().div_(255.0).contiguous(
        memory_format=torch.channels_last)


def save_vae(path: str | Path, model: VAE, camera: dict[str, Any],
             extra: dict[str, Any] | None = None) -> Path:
    """Write the checkpoint atomically: weights, constructor args, camera config."""
    meta = {"format": CHECKPOINT_FORMAT, "kwargs": model.kwargs, "camera": camera,
            **(extra or {})}
    state = {key: value.detach().cpu().contiguous() for key, value in
             model.state_dict().items()}
    path = Path(path)
    with atomic_write(path) as handle:
        torch.save({"state_dict": state, "meta": json.dumps(meta)}, handle)
    return path


SHIPPED_VAES = Path(__file__).resolve().parent.parent / "pretrained" / "vaes"  # NAME.pt


def shipped_vaes() -> list[str]:
    """The names of the VAEs shipped with the package (``--vae NAME``)."""
    return sorted(p.stem for p in SHIPPED_VAES.glob("*.pt")) if SHIPPED_VAES.is_dir() else []


def vae_path(name_or_path: str | Path) -> Path:
    """A checkpoint's path: ``name_or_path`` itself, or for the name of a shipped VAE
    (``town``: the town encoder) its file in the package."""
    path = Path(name_or_path)
    shipped = SHIPPED_VAES / f"{name_or_path}.pt"
    if not path.is_file() and path.name == str(name_or_path) and shipped.is_file():
        return shipped
    return path


def load_vae(path: str | Path) -> tuple[VAE, dict[str, Any]]:
    """Rebuild a VAE from its checkpoint (no code from the file is ever executed);
    ``path`` may name a shipped VAE (:func:`vae_path`)."""
    path = vae_path(path)
    if not path.is_file():
        names = ", ".join(shipped_vaes()) or "none"
        raise InputNotFoundError(f"VAE checkpoint not found: {path}. Train one with"
                                 " 'python train.py vae --data FRAMES.npz --out PATH', or"
                                 f" name a shipped one ({names}).")
    try:
        blob = torch.load(path, map_location="cpu", weights_only=True)
        meta = json.loads(blob["meta"])
        state = blob["state_dict"]
    except Exception as exc:  # noqa: BLE001 - pickle, zip and key errors alike
        raise CheckpointError(f"{path} is not a urbandrive VAE checkpoint (torch could not read it"
                              f" as one: {type(exc).__name__}). Train one with 'python train.py"
                              " vae'.") from None
    if not isinstance(meta, dict) or meta.get("format") != CHECKPOINT_FORMAT:
        raise CheckpointError(f"{path} is not a urbandrive VAE checkpoint (format"
                              f" {meta.get('format') if isinstance(meta, dict) else None!r},"
                              f" expected {CHECKPOINT_FORMAT!r}).")
    model = VAE(**meta["kwargs"])
    model.load_state_dict(state)
    model.eval()
    return model, meta


_CACHE: dict[tuple[str, float], tuple[VAE, dict[str, Any]]] = {}


def load_vae_cached(path: str | Path) -> tuple[VAE, dict[str, Any]]:
    """:func:`load_vae`, once per process and file version (envs share the model)."""
    resolved = vae_path(Path(path).expanduser()).resolve()
    key = (str(resolved), resolved.stat().st_mtime if resolved.is_file() else 0.0)
    if key not in _CACHE:
        _CACHE[key] = load_vae(resolved)
    return _CACHE[key]


def check_camera(meta: dict[str, Any], camera: dict[str, Any], path: str | Path) -> None:
    """Refuse a checkpoint trained on frames from a different camera."""
    if meta["camera"] != camera:
        differ = sorted(k for k in set(camera) | set(meta["camera"])
                        if camera.get(k) != meta["camera"].get(k))
        raise CheckpointError(
            f"VAE {path} was trained on camera {meta['camera']}, but this env's camera is"
            f" {camera} (they differ in {', '.join(differ)}). Use the checkpoint's camera"
            " settings (observation.camera) or train a VAE on frames from this camera.")


class _MeanEncoder(nn.Module):
    """frames (N, 3, H, W) in [0, 1] -> mu: the part of the VAE a latent agent needs."""

    def __init__(self, model: VAE) -> None:
        super().__init__()
        self.model = model

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.model.encode(x)[0]


@contextlib.contextmanager
def _onednn_disabled():
    """oneDNN off for the calls inside (``torch.backends.mkldnn.flags`` does the same but
    warns about TF32 on every call)."""
    previous = torch._C._get_mkldnn_enabled()
    torch._C._set_mkldnn_enabled(False)
    try:
        yield
    finally:
        torch._C._set_mkldnn_enabled(previous)


class FrozenEncoder:
    """The VAE's encoder, frozen: frames in, latent means out (no sampling, no grads).

    One frame at a time (the env's step) runs PyTorch's native im2col convolutions with
    oneDNN off, and the last convolution, which has few output positions and the largest
    weights, as one matrix product: for a single frame this beats oneDNN on CPU (see the
    latent row of ``urbandrive bench``). Batches run a traced module optimised
    for inference (oneDNN), which wins there. Both give the same mu to float rounding.
    """

    def __init__(self, model: VAE) -> None:
        self.model = model.eval()
        for parameter in self.model.parameters():
            parameter.requires_grad_(False)
        self.latent_dim = model.latent_dim
        self._batch_module = None
        convs = [layer for layer in model.encoder if isinstance(layer, nn.Conv2d)]
        self._convs = [(conv.weight, conv.bias) for conv in convs[:-1]]
        last = convs[-1]
        self._last = (last.weight.reshape(last.out_channels, -1).t().contiguous(), last.bias)

    @property
    def forward_batch(self):
        """The batch module, traced on first use: tracing takes seconds, and an env that
        encodes one frame per step never needs it."""
        if self._batch_module is None:
            self._batch_module = self._optimised(self.model)
        return self._batch_module

    @staticmethod
    def _optimised(model: VAE):
        example = torch.zeros(2, 3, model.height, model.width)
        module = _MeanEncoder(model).eval()
        try:
            with warnings.catch_warnings(), torch.inference_mode():
                warnings.simplefilter("ignore")  # TorchScript is deprecated, still shipped
                # check_trace would run the module twice more to compare outputs, and
                # only warn (the warnings are ignored here): about 2 s for nothing
                traced = torch.jit.trace(module, example, check_trace=False)
                return torch.jit.optimize_for_inference(traced)
        except Exception:  # noqa: BLE001 - any tracing failure falls back to eager
            return module

    def forward_single(self, x: torch.Tensor) -> torch.Tensor:
        """(1, 3, H, W) -> (1, latent): the batch-1 fast path."""
        with _onednn_disabled():
            h = self.model._pad(x)
            for weight, bias in self._convs:
                h = F.conv2d(h, weight, bias, stride=STRIDE).relu_()
            patches = F.unfold(h, KERNEL, stride=STRIDE)[0].t()  # (positions, C*k*k)
            weight, bias = self._last
            h = torch.addmm(bias, patches, weight).relu_()  # (positions, channels)
            features = h.t().reshape(1, -1)  # channel-major, as nn.Flatten of (C, rows, cols)
            return self.model.fc_mu(features)

    @torch.inference_mode()
    def __call__(self, frames: np.ndarray) -> np.ndarray:
        """uint8 (N, H, W, 3) or (H, W, 3) -> float32 (N, latent) or (latent,)."""
        single = frames.ndim == 3
        batch = torch.from_numpy(np.ascontiguousarray(frames[None] if single else frames))
        x = batch.permute(0, 3, 1, 2).float().div_(255.0).contiguous()
        forward = self.forward_single if x.shape[0] == 1 else self.forward_batch
        out = forward(x).numpy().astype(np.float32, copy=True)
        return out[0] if single else out
