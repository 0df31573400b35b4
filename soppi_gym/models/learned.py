"""A recurrent one-step dynamics model learned from simulator data (the paper's "recurrent neural
network" that provides gradients where the simulator is not differentiable).

:class:`RecurrentDynamicsModel` is a GRU (or LSTM) over a short history of ``(x, u)`` pairs that predicts
the change of the state over the last step, ``x_{t+1} = x_t + Δ(history)``, with inputs and outputs
normalised by the training data's statistics (stored with the weights). It is trained on windows of 1 to
``history`` pairs, so it also predicts from the current pair alone, which is how the planners call it
(``step(x, u)``: the MuJoCo state ``[qpos, qvel]`` is Markov, the history only helps the fit).

:func:`~soppi_gym.experiments.collect.collect_transitions` records episodes from a simulator,
:func:`train_model` fits the model and reports the held-out one-step error against the zero-change baseline
``x_{t+1} = x_t``, and
:meth:`RecurrentDynamicsModel.save` / :meth:`~RecurrentDynamicsModel.load` write a small file that loads
with ``torch.load(weights_only=True)``.
"""

from __future__ import annotations

import zipfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import Tensor, nn
from tqdm import tqdm

__all__ = [
    "MAX_EXPANSION",
    "METADATA_BOUNDS",
    "RecurrentDynamicsModel",
    "Transitions",
    "WeightsError",
    "check_declared_shapes",
    "check_state_dict",
    "one_step_errors",
    "read_weights_file",
    "split_episodes",
    "train_model",
]

_FORMAT = "soppi_gym.recurrent_dynamics/1"


class WeightsError(ValueError):
    """A weights file that is missing, corrupt, or made for another env or model shape."""


@dataclass
class Transitions:
    """Recorded episodes: ``states[i]`` [T_i + 1, nx] and ``actions[i]`` [T_i, nu]."""

    states: list[np.ndarray]
    actions: list[np.ndarray]

    @property
    def num_steps(self) -> int:
        """The number of recorded transitions."""
        return sum(len(a) for a in self.actions)


class RecurrentDynamicsModel(nn.Module):
    """``x_{t+1} = x_t + Δ``, Δ from a GRU/LSTM over the last ``L ≤ history`` normalised ``(x, u)`` pairs.

    Args:
        nx, nu: state and action sizes.
        hidden_size: width of the recurrent layer(s) and the output layer.
        num_layers: recurrent layers.
        history: the longest history the model is trained on.
        cell: ``"gru"`` or ``"lstm"``.
        env_id: the env the model was trained on (checked when loading).
    """

    differentiable = True

    def __init__(
        self,
        nx: int,
        nu: int,
        hidden_size: int = 128,
        num_layers: int = 1,
        history: int = 4,
        cell: str = "gru",
        env_id: str | None = None,
    ) -> None:
        super().__init__()
        for name, value in (("nx", nx), ("nu", nu), ("hidden_size", hidden_size), ("num_layers", num_layers),
                            ("history", history)):
            if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                raise ValueError(f"{name} must be a positive integer, got {value!r}")
        if cell not in ("gru", "lstm"):
            raise ValueError(f"cell must be 'gru' or 'lstm', got {cell!r}")
        self.nx, self.nu = nx, nu
        self.hidden_size, self.num_layers, self.history, self.cell = hidden_size, num_layers, history, cell
        self.env_id = env_id
        recurrent = nn.GRU if cell == "gru" else nn.LSTM
        self.recurrent = recurrent(nx + nu, hidden_size, num_layers=num_layers, batch_first=True)
        self.head = nn.Sequential(nn.Linear(hidden_size, hidden_size), nn.Tanh(), nn.Linear(hidden_size, nx))
        for name, size in (("x_mean", nx), ("x_std", nx), ("u_mean", nu), ("u_std", nu), ("dx_mean", nx),
                           ("dx_std", nx)):
            self.register_buffer(name, torch.zeros(size) if name.endswith("mean") else torch.ones(size))

    # -- the model -----------------------------------------------------------------------------------
    def set_normalisation(self, transitions: Transitions) -> None:
        """Input and output statistics from ``transitions`` (std floored at 1e-6)."""
        x = np.concatenate([s[:-1] for s in transitions.states])
        dx = np.concatenate([np.diff(s, axis=0) for s in transitions.states])
        u = np.concatenate(transitions.actions)
        for name, values in (("x", x), ("u", u), ("dx", dx)):
            getattr(self, f"{name}_mean").copy_(torch.from_numpy(values.mean(0)))
            getattr(self, f"{name}_std").copy_(torch.from_numpy(np.maximum(values.std(0), 1e-6)))

    def forward(self, states: Tensor, actions: Tensor) -> Tensor:
        """The next state after a history: ``states`` [N, L, nx], ``actions`` [N, L, nu] -> [N, nx]."""
        dtype = self.x_mean.dtype
        xs, us = states.to(dtype), actions.to(dtype)
        inputs = torch.cat(((xs - self.x_mean) / self.x_std, (us - self.u_mean) / self.u_std), dim=-1)
        output, _ = self.recurrent(inputs)
        delta = self.head(output[:, -1]) * self.dx_std + self.dx_mean
        return (xs[:, -1] + delta).to(states.dtype)

    def step(self, x: Tensor, u: Tensor) -> Tensor:
        """One step from the current pair alone (the Dynamics contract): [K, nx], [K, nu] -> [K, nx]."""
        return self.forward(x.unsqueeze(1), u.unsqueeze(1))

    # -- files ---------------------------------------------------------------------------------------
    def metadata(self) -> dict[str, Any]:
        """What :meth:`load` checks: format, shapes, architecture, env."""
        return {"format": _FORMAT, "nx": self.nx, "nu": self.nu, "hidden_size": self.hidden_size,
                "num_layers": self.num_layers, "history": self.history, "cell": self.cell, "env_id": self.env_id}

    def save(self, path: str | Path, extra: dict[str, Any] | None = None) -> Path:
        """Write the weights and metadata (atomically) to ``path``; ``extra`` (plain numbers and strings,
        e.g. the held-out errors) is stored too."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        payload = {"metadata": self.metadata(), "extra": dict(extra or {}),
                   "state_dict": {k: v.detach().cpu().float() for k, v in self.state_dict().items()}}
        temporary = path.with_name(path.name + ".tmp")
        torch.save(payload, temporary)
        temporary.replace(path)
        return path

    @classmethod
    def load(
        cls, path: str | Path, nx: int | None = None, nu: int | None = None,
        env_id: str | tuple[str, ...] | None = None,
    ) -> RecurrentDynamicsModel:
        """Load a file written by :meth:`save` (``torch.load(weights_only=True)``), in eval mode.

        The file's metadata is checked against its own tensors before the model is built: every tensor the
        declared ``nx``, ``nu``, ``hidden_size``, ``num_layers`` and ``cell`` need must be in the file with
        the declared shape (so a small file cannot make the loader allocate a large model), the sizes must lie
        within :data:`METADATA_BOUNDS`, and every tensor must be finite.

        Args:
            path: the weights file.
            nx, nu, env_id: when given, the file must match them (``env_id`` may be a tuple of accepted ids).

        Raises:
            WeightsError: naming the file and what is wrong (missing, corrupt, another format, a
                mismatched env or shape, a metadata field out of bounds or not fitting the tensors,
                non-finite weights).
        """
        path = Path(path)
        if not path.is_file():
            raise WeightsError(f"weights file {path} does not exist (train one: python -m soppi_gym.train_dynamics)")
        payload = read_weights_file(path)
        meta = payload.get("metadata") if isinstance(payload, dict) else None
        if not isinstance(meta, dict) or meta.get("format") != _FORMAT:
            raise WeightsError(f"weights file {path} is not a {_FORMAT} file (metadata: {meta!r})")
        _check_metadata(path, meta)
        accepted_ids = (env_id,) if isinstance(env_id, str) else env_id
        for name, expected in (("nx", nx), ("nu", nu), ("env_id", env_id)):
            matches = meta.get(name) in accepted_ids if name == "env_id" and expected is not None \
                else meta.get(name) == expected
            if expected is not None and meta.get(name) is not None and not matches:
                raise WeightsError(
                    f"weights file {path} was trained for {name}={meta[name]!r}, but this task has {name}={expected!r}"
                )
        state_dict = check_state_dict(path, payload.get("state_dict"))
        arguments = (meta["nx"], meta["nu"], meta["hidden_size"], meta["num_layers"], meta["history"], meta["cell"],
                     meta.get("env_id"))
        with torch.device("meta"):  # the declared shapes, without allocating them
            declared = {k: tuple(v.shape) for k, v in cls(*arguments).state_dict().items()}
        fields = ", ".join(f"{k}={meta[k]!r}" for k in ("nx", "nu", "hidden_size", "num_layers", "cell"))
        check_declared_shapes(path, declared, state_dict, f"its metadata ({fields})")
        model = cls(*arguments)
        model.load_state_dict(state_dict)
        extra = payload.get("extra", {})
        model.extra = extra if isinstance(extra, dict) else {}
        return model.eval()


METADATA_BOUNDS = {"nx": 1 << 16, "nu": 1 << 16, "hidden_size": 1 << 14, "num_layers": 64, "history": 1 << 16}
"""The largest value :meth:`RecurrentDynamicsModel.load` accepts for each size its files declare."""

MAX_EXPANSION = 4
"""A weights archive may unpack to at most this many times its size on disk (plus 1 MiB) before it is read."""


def read_weights_file(path: str | Path) -> Any:
    """The payload of a torch weights file, read with ``torch.load(weights_only=True)`` (no code runs).

    A zip archive (what ``torch.save`` writes) whose entries declare more than :data:`MAX_EXPANSION` times its
    size on disk is refused before anything is unpacked (``torch.save`` stores entries uncompressed).

    Raises:
        WeightsError: naming the file, when it is missing, corrupt, not a torch file, or over-compressed.
    """
    path = Path(path)
    if not path.is_file():
        raise WeightsError(f"weights file {path} does not exist")
    size = path.stat().st_size
    if zipfile.is_zipfile(path):
        try:
            with zipfile.ZipFile(path) as archive:
                unpacked = sum(info.file_size for info in archive.infolist())
        except (OSError, zipfile.BadZipFile) as error:
            raise WeightsError(f"weights file {path} is corrupt: {error}") from error
        if unpacked > MAX_EXPANSION * size + (1 << 20):
            raise WeightsError(f"weights file {path} unpacks to {unpacked} bytes from {size} on disk (at most "
                               f"{MAX_EXPANSION}x plus 1 MiB): refused as a compressed archive, not torch.save's")
    try:
        return torch.load(path, map_location="cpu", weights_only=True)
    except Exception as error:
        raise WeightsError(f"weights file {path} is corrupt or not a torch file: {error}") from error


def check_state_dict(path: str | Path, state_dict: Any) -> dict[str, Tensor]:
    """``state_dict`` if it maps names to finite floating tensors; raises :class:`WeightsError` naming
    ``path`` and the first offending entry otherwise."""
    if not isinstance(state_dict, dict) or not state_dict:
        raise WeightsError(f"weights file {path} has no state_dict (a non-empty dict of name -> tensor), got "
                           f"{type(state_dict).__name__}")
    for name, tensor in state_dict.items():
        if not isinstance(name, str) or not isinstance(tensor, Tensor):
            raise WeightsError(f"weights file {path}: state_dict entry {name!r} is not a named tensor "
                               f"({type(tensor).__name__})")
        if not tensor.is_floating_point():
            raise WeightsError(f"weights file {path}: tensor {name!r} has dtype {tensor.dtype}, expected a float dtype")
        if not bool(torch.isfinite(tensor).all()):
            raise WeightsError(f"weights file {path}: tensor {name!r} holds NaN or infinite values")
    return state_dict


def check_declared_shapes(path: str | Path, declared: dict[str, tuple[int, ...]], state_dict: dict[str, Tensor],
                          source: str) -> None:
    """Raise :class:`WeightsError` unless ``state_dict`` holds exactly the tensors ``declared`` names, with
    the declared shapes; ``source`` says where the declaration came from (for the message)."""
    missing = sorted(set(declared) - set(state_dict))
    unexpected = sorted(set(state_dict) - set(declared))
    if missing or unexpected:
        raise WeightsError(f"weights file {path} does not fit {source}: missing tensors {missing[:5]}, "
                           f"unexpected tensors {unexpected[:5]}")
    for name, shape in declared.items():
        if tuple(state_dict[name].shape) != shape:
            raise WeightsError(f"weights file {path} does not fit {source}: it declares shape {shape} for "
                               f"{name!r}, the file holds {tuple(state_dict[name].shape)}")


def _check_metadata(path: Path, meta: dict[str, Any]) -> None:
    """Each declared size a positive integer within :data:`METADATA_BOUNDS`, ``cell`` gru or lstm."""
    for name, bound in METADATA_BOUNDS.items():
        value = meta.get(name)
        if not isinstance(value, int) or isinstance(value, bool) or not 1 <= value <= bound:
            raise WeightsError(f"weights file {path}: metadata field {name} must be an integer in [1, {bound}], "
                               f"got {value!r}")
    if meta.get("cell") not in ("gru", "lstm"):
        raise WeightsError(f"weights file {path}: metadata field cell must be 'gru' or 'lstm', "
                           f"got {meta.get('cell')!r}")
    if meta.get("env_id") is not None and not isinstance(meta["env_id"], str):
        raise WeightsError(f"weights file {path}: metadata field env_id must be a string or null, "
                           f"got {meta['env_id']!r}")


def _windows(transitions: Transitions, length: int) -> tuple[Tensor, Tensor, Tensor]:
    """All windows of ``length`` pairs: states [N, L, nx], actions [N, L, nu], next states [N, nx]."""
    xs, us, ys = [], [], []
    for s, a in zip(transitions.states, transitions.actions, strict=True):
        T = len(a)
        if length > T:
            continue
        index = np.arange(length)[None] + np.arange(T - length + 1)[:, None]  # [N, L]
        xs.append(s[index])
        us.append(a[index])
        ys.append(s[index[:, -1] + 1])
    if not xs:
        raise ValueError(f"no episode has {length} transitions")
    return (torch.from_numpy(np.concatenate(xs)), torch.from_numpy(np.concatenate(us)),
            torch.from_numpy(np.concatenate(ys)))


def one_step_errors(model: RecurrentDynamicsModel, transitions: Transitions) -> dict[str, float]:
    """Held-out one-step errors: the model's and the zero-change baseline's (``x_{t+1} = x_t``) mean
    squared error, both in units of the data's per-dimension std of Δx (so every state dim counts alike),
    with the model's prediction from the current pair alone (as the planners use it)."""
    x, u, y = _windows(transitions, 1)
    with torch.no_grad():
        predicted = model(x.float(), u.float()).double()
    scale = model.dx_std.double()
    return {
        "model_mse": float((((predicted - y) / scale) ** 2).mean()),
        "zero_change_mse": float((((x[:, -1] - y) / scale) ** 2).mean()),
        "num_transitions": int(y.shape[0]),
    }


def train_model(
    model: RecurrentDynamicsModel,
    train: Transitions,
    epochs: int = 30,
    batch_size: int = 256,
    learning_rate: float = 1e-3,
    seed: int = 0,
    progress: bool = False,
    log: Callable[[str], None] | None = None,
) -> list[float]:
    """Fit ``model`` on windows of 1 to ``model.history`` pairs (each minibatch one length) with Adam on
    the normalised Δx; returns the mean training loss of each epoch."""
    for name, value in (("epochs", epochs), ("batch_size", batch_size)):
        if not isinstance(value, int) or value < 1:
            raise ValueError(f"{name} must be a positive integer, got {value!r}")
    torch.manual_seed(seed)
    model.set_normalisation(train)
    windows = {L: _windows(train, L) for L in range(1, model.history + 1)}
    optimizer = torch.optim.Adam(model.parameters(), lr=learning_rate)
    generator = torch.Generator().manual_seed(seed)
    losses = []
    model.train()
    for epoch in tqdm(range(epochs), disable=not progress, desc="train", unit="epoch"):
        batches = []
        for L, (x, _, _) in windows.items():
            order = torch.randperm(x.shape[0], generator=generator)
            batches += [(L, order[i : i + batch_size]) for i in range(0, x.shape[0], batch_size)]
        shuffle = torch.randperm(len(batches), generator=generator).tolist()
        total, count = 0.0, 0
        for b in shuffle:
            L, idx = batches[b]
            x, u, y = windows[L]
            xs, us, ys = x[idx].float(), u[idx].float(), y[idx].float()
            predicted = model(xs, us)
            loss = (((predicted - ys) / model.dx_std) ** 2).mean()
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            total += float(loss.detach()) * len(idx)
            count += len(idx)
        losses.append(total / count)
        if log is not None:
            log(f"epoch {epoch + 1}/{epochs}: train loss {losses[-1]:.4g}")
    model.eval()
    return losses


def split_episodes(transitions: Transitions, held_out: float = 0.2) -> tuple[Transitions, Transitions]:
    """Split whole episodes (the last ``held_out`` fraction of them, at least one) off for evaluation;
    a single episode is split in time instead."""
    if not 0 < held_out < 1:
        raise ValueError(f"held_out must be in (0, 1), got {held_out!r}")
    n = len(transitions.actions)
    if n >= 2:
        k = max(1, round(n * held_out))
        return (Transitions(transitions.states[:-k], transitions.actions[:-k]),
                Transitions(transitions.states[-k:], transitions.actions[-k:]))
    s, a = transitions.states[0], transitions.actions[0]
    cut = max(1, int(len(a) * (1 - held_out)))
    return Transitions([s[: cut + 1]], [a[:cut]]), Transitions([s[cut:]], [a[cut:]])

