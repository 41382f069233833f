"""The actuator network (Hwangbo et al. 2019): position error and velocity history -> joint torque.

Per joint type (hip, thigh, calf) one MLP 6 -> 32 -> 32 -> 32 -> 1 with softsign activations, shared by
the four joints of that type. Input at substep t: [e_t, e_{t-1}, e_{t-2}, dq_t, dq_{t-1}, dq_{t-2}] with
e = q_des - q [rad], dq [rad/s], each divided by a per-type scale fitted from the log; output times a
per-type torque scale [N m]. Inputs are clamped to the largest magnitudes seen in the training log
(``in_clip``), so a target far outside it acts like the largest trained error (the motor saturates
there) instead of extrapolating the net. The three nets are stored stacked, so one batched matmul per
layer evaluates every joint of every env (``ActuatorNetRuntime``).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from importlib import resources

import numpy as np
import torch

from trainers.atomic import atomic_path
from trainers.errors import UserInputError
from trainers.robot import constants as C

HIDDEN = (32, 32, 32)
HISTORY = 3
N_TYPES = len(C.PARTS)
# joint index -> type index (0 hip, 1 thigh, 2 calf) in the project's joint order
JOINT_TYPE = np.array([C.PARTS.index(name.split("_")[1]) for name in C.JOINT_NAMES])
# joints grouped by type: TYPE_ORDER[k*4:(k+1)*4] are the joints of type k
TYPE_ORDER = np.argsort(JOINT_TYPE, kind="stable")


def softsign(x: torch.Tensor) -> torch.Tensor:
    """x / (1 + |x|)."""
    return x / (1.0 + x.abs())


class ActuatorNet(torch.nn.Module):
    """Three stacked per-type MLPs. ``forward`` takes x (3, rows, 6) and returns torques (3, rows)."""

    def __init__(self):
        super().__init__()
        sizes = (2 * HISTORY, *HIDDEN, 1)
        self.weights = torch.nn.ParameterList()
        self.biases = torch.nn.ParameterList()
        for n_in, n_out in zip(sizes[:-1], sizes[1:]):
            w = torch.empty(N_TYPES, n_in, n_out)
            for k in range(N_TYPES):
                torch.nn.init.xavier_uniform_(w[k].T)
            self.weights.append(torch.nn.Parameter(w))
            self.biases.append(torch.nn.Parameter(torch.zeros(N_TYPES, 1, n_out)))
        self.register_buffer("in_scale", torch.ones(N_TYPES, 1, 2 * HISTORY))
        self.register_buffer("in_clip", torch.full((N_TYPES, 1, 2 * HISTORY), float("inf")))
        self.register_buffer("out_scale", torch.ones(N_TYPES, 1, 1))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        h = torch.maximum(torch.minimum(x, self.in_clip), -self.in_clip) / self.in_scale
        last = len(self.weights) - 1
        for i, (w, b) in enumerate(zip(self.weights, self.biases)):
            h = torch.baddbmm(b, h, w)
            if i < last:
                h = softsign(h)
        return (h * self.out_scale).squeeze(-1)


@dataclass
class ActuatorNetFile:
    """A saved net with the metadata of its fit (source log, metrics)."""

    net: ActuatorNet
    meta: dict


def default_net_path() -> str:
    """Path of the actuator net shipped in the package (fitted from reference-plant logs)."""
    return str(resources.files("trainers.actuator").joinpath("assets/go2_actuator_net.pt"))


def save_net(net: ActuatorNet, meta: dict, path: str) -> None:
    """Write net + metadata atomically (temp file, then rename)."""
    with atomic_path(path) as tmp:
        torch.save({"format": "idh-actuator-net/1", "state_dict": net.state_dict(), "meta": meta}, tmp)


def load_net(path: str | None = None) -> ActuatorNetFile:
    """Load a net saved by ``save_net``; raise UserInputError with one line if the file is not one."""
    path = path or default_net_path()
    if not os.path.isfile(path):
        raise UserInputError(f"actuator net {path!r} does not exist; fit one with `lab actuator fit --log LOG --out {path}`")
    try:
        blob = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:
        raise UserInputError(f"actuator net {path!r} could not be read ({type(exc).__name__}); "
                         "it must be written by `lab actuator fit`") from None
    if not isinstance(blob, dict) or blob.get("format") != "idh-actuator-net/1":
        raise UserInputError(f"actuator net {path!r} is not an actuator net file written by `lab actuator fit`")
    net = ActuatorNet()
    try:
        net.load_state_dict(blob["state_dict"])
    except (KeyError, RuntimeError, TypeError, AttributeError):  # torch's error lists every key: one line here
        raise UserInputError(f"actuator net {path!r} holds weights of another shape or names; it must be "
                             "written by `lab actuator fit`") from None
    if not isinstance(blob.get("meta"), dict):
        raise UserInputError(f"actuator net {path!r} lacks its fit record ('meta'); it must be written by `lab actuator fit`")
    net.eval()
    return ActuatorNetFile(net, blob["meta"])


def by_type(a: torch.Tensor) -> torch.Tensor:
    """View (3 types, N, 4 legs) of a contiguous (N, 12) tensor in the project's joint order (leg-major, then
    hip, thigh, calf): a.reshape(N, 4, 3) with the type axis moved first. No copy."""
    return a.reshape(a.shape[0], len(C.LEGS), N_TYPES).permute(2, 0, 1)


assert (by_type(torch.arange(12)[None])[:, 0].ravel().numpy() == TYPE_ORDER).all()  # groups joints like TYPE_ORDER


class ActuatorNetRuntime:
    """Batched evaluation for (num_envs, 12) joints on ``device``, keeping the e/dq history of the last substeps.

    The net's input buffer x (3 types, N envs x 4 legs, 6) is itself the history, used as a ring:
    at phase p, column p holds e_t, column (p + 1) % 3 holds e_{t-1} ... (likewise dq in columns 3-5).
    Instead of shifting columns every substep, the first layer's weight rows are permuted to match the
    phase (one precomputed copy per phase). Input and output scales are folded into the first and last
    layers, and rows are evaluated in chunks whose activations stay in cache; every view the loop
    touches is made once here. Inputs and outputs move between (N, 12) and the type-major buffers
    through strided views (``by_type``), not gathers. Same numbers as ``ActuatorNet.forward``.
    """

    CHUNK = 1024  # rows per type per chunk

    def __init__(self, num_envs: int, net: ActuatorNet, device: str | torch.device = "cpu"):
        self.net = net
        rows = 4 * num_envs
        self._x = torch.zeros(N_TYPES, rows, 2 * HISTORY, device=device)
        x4 = self._x.view(N_TYPES, num_envs, 4, 2 * HISTORY)
        self._e_cols = [x4[..., c] for c in range(HISTORY)]  # (3, N, 4) views of ring column c
        self._dq_cols = [x4[..., HISTORY + c] for c in range(HISTORY)]
        w = [p.detach().to(device).clone() for p in net.weights]
        b = [p.detach().to(device).clone() for p in net.biases]
        in_scale, out_scale = net.in_scale.detach().to(device), net.out_scale.detach().to(device)
        w[0] = w[0] / in_scale.transpose(1, 2)  # (x / s) W = x (W / s^T)
        w[-1] = w[-1] * out_scale
        b[-1] = b[-1] * out_scale
        self._w_rest, self._b = w[1:], b
        self._w0 = []  # per phase p: row for ring column c is the weight of lag (p - c) % 3
        for p in range(HISTORY):
            perm = [(p - c) % HISTORY for c in range(HISTORY)]
            perm = perm + [HISTORY + k for k in perm]
            self._w0.append(w[0][:, perm, :].contiguous())
        self._phase = 0
        chunk = min(self.CHUNK, rows)
        width = HIDDEN[0]
        pp = [torch.empty(N_TYPES, chunk, width, device=device) for _ in range(2)]
        tmp = torch.empty(N_TYPES, chunk, width, device=device)
        self._out = torch.empty(N_TYPES, rows, 1, device=device)
        self._out_by_type = self._out.view(N_TYPES, num_envs, 4)
        self._chunks = []  # per chunk: input rows, two ping-pong activations, softsign scratch, output rows
        for c in range(0, rows, chunk):
            n = min(chunk, rows - c)
            self._chunks.append((self._x[:, c:c + n], pp[0][:, :n], pp[1][:, :n], tmp[:, :n], self._out[:, c:c + n]))
        self._tau = torch.empty((num_envs, 12), dtype=torch.float64, device=device)
        self._tau_by_type = by_type(self._tau)
        clip = net.in_clip.detach().to(device)[:, 0]  # (3, 6): e clip in [0], dq clip in [HISTORY]
        self._e_clip = clip[:, 0].reshape(N_TYPES, 1, 1).double()
        self._dq_clip = clip[:, HISTORY].reshape(N_TYPES, 1, 1).double()

    def reset(self, ids, e: torch.Tensor, dq: torch.Tensor) -> None:
        """Fill the history of envs ``ids`` with the current e and dq (len(ids), 12)."""
        e_g = by_type(e.contiguous()).clamp(-self._e_clip, self._e_clip)
        dq_g = by_type(dq.contiguous()).clamp(-self._dq_clip, self._dq_clip)
        for c in range(HISTORY):
            self._e_cols[c][:, ids] = e_g.float()
            self._dq_cols[c][:, ids] = dq_g.float()

    @torch.no_grad()
    def _forward(self, w0: torch.Tensor) -> torch.Tensor:
        """Net output (3, 4N, 1) for the input buffer, chunk by chunk."""
        w1, w2, w3 = self._w_rest
        b0, b1, b2, b3 = self._b
        for x, h0, h1, tmp, out in self._chunks:
            torch.baddbmm(b0, x, w0, out=h0)
            self._softsign_(h0, tmp)
            torch.baddbmm(b1, h0, w1, out=h1)
            self._softsign_(h1, tmp)
            torch.baddbmm(b2, h1, w2, out=h0)
            self._softsign_(h0, tmp)
            torch.baddbmm(b3, h0, w3, out=out)
        return self._out

    @staticmethod
    def _softsign_(h: torch.Tensor, tmp: torch.Tensor) -> None:
        """h <- h / (1 + |h|) in place, ``tmp`` as scratch."""
        torch.abs(h, out=tmp)
        tmp.add_(1.0)
        h.div_(tmp)

    @torch.no_grad()
    def torque(self, e: torch.Tensor, dq: torch.Tensor) -> torch.Tensor:
        """Torque (num_envs, 12) [N m] for this substep's e = q_des - q and dq, contiguous float64 (the tensor
        is reused)."""
        p = self._phase = (self._phase + 1) % HISTORY
        # clamp in float64, stored in the float32 ring column
        self._e_cols[p].copy_(by_type(e).clamp(-self._e_clip, self._e_clip))
        self._dq_cols[p].copy_(by_type(dq).clamp(-self._dq_clip, self._dq_clip))
        self._forward(self._w0[p])
        self._tau_by_type.copy_(self._out_by_type)
        return self._tau
