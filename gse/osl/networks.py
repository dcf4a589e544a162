"""The two OSL-DNN networks (paper section II-D-2) as torch modules over (batch, 50, n_in) windows.

GaussianNoise(σ = 0.01) → LSTM(10, Keras semantics with ``activation="sigmoid"``) →
TimeDistributed Dense(2, sigmoid) → Flatten → Dense(30) → Dense(10) → Dense(n_out), all sigmoid.

Keras' LSTM carries one bias vector and applies ``activation`` to the cell candidate and to the
cell state on output; with ``activation="sigmoid"`` every nonlinearity in the cell is a sigmoid.
That gives 40·(n_in + 11) LSTM parameters and the paper's totals: 3,904 (equilibrium, 2 → 2) and
4,006 (impedance, 4 → 4). Gate order is Keras': input, forget, candidate, output.

Training runs the recurrence through a hand-written autograd function: forward and backward
through time in compiled numba loops that run along the batch (time-major, samples innermost,
so they vectorise), the batch split across the intra-op threads; the input projection of all
50 steps is one matmul outside it. Inference and export use a plain loop of torch ops that
traces cleanly; tests hold the two to the same outputs, gradients and training losses.
"""

from __future__ import annotations

import math
import os
import threading
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import torch
from numba import njit
from torch import nn

from gse.errors import ModelError
from gse.osl.conversion import NETWORK_CHANNELS, WINDOW
UNITS = 10
NOISE_SIGMA = 0.01


class GaussianNoise(nn.Module):
    """Adds N(0, σ²) to the input while training; the identity otherwise (as Keras' layer)."""

    def __init__(self, sigma: float = NOISE_SIGMA):
        super().__init__()
        self.sigma = float(sigma)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if self.training and self.sigma > 0:
            return x + self.sigma * torch.randn_like(x)
        return x


# The recurrence runs in compiled loops (numba) along the batch, which lies innermost so the
# loops vectorise, and the batch is split across the torch intra-op thread count: each thread
# runs its share of the windows with the GIL released and its own ∂W_h, summed afterwards.
@njit(nogil=True, cache=True, fastmath={"contract"})
def _sigmoid_f32(a, scratch):
    """a ← σ(a) in float32, with an exp written so that LLVM vectorises it (Cephes' expf:
    2^n·P(r), relative error ≈ 1e-7); ``scratch`` is an int32 buffer at least as long as ``a``."""
    two_n = scratch.view(np.float32)
    for b in range(a.shape[0]):
        x = -a[b]
        x = min(max(x, np.float32(-87.0)), np.float32(88.0))
        n = np.floor(x * np.float32(1.44269504) + np.float32(0.5))
        r = x - n * np.float32(0.693359375) - n * np.float32(-2.12194440e-4)
        p = np.float32(1.9875691500e-4)
        p = p * r + np.float32(1.3981999507e-3)
        p = p * r + np.float32(8.3334519073e-3)
        p = p * r + np.float32(4.1665795894e-2)
        p = p * r + np.float32(1.6666665459e-1)
        p = p * r + np.float32(5.0000001201e-1)
        a[b] = p * r * r + r + np.float32(1.0)
        scratch[b] = (np.int32(n) + np.int32(127)) << np.int32(23)
    for b in range(a.shape[0]):
        a[b] = np.float32(1.0) / (np.float32(1.0) + a[b] * two_n[b])


@njit(nogil=True, cache=True)
def _sigmoid_f64(a, scratch):
    for b in range(a.shape[0]):
        a[b] = 1.0 / (1.0 + math.exp(-a[b]))


@njit(nogil=True, cache=True, fastmath={"contract"})
def _forward(zx, w_h, act, cell, sig_cell, hidden, lo, hi, sigmoid):
    """Time-major, batch innermost. zx, act: (T, 4H, B); w_h: (H, 4H); cell, hidden: (T + 1, H, B)
    with row 0 the zero initial state; sig_cell: (T, H, B). Fills samples lo:hi."""
    steps, width, _ = zx.shape
    units = width // 4
    n = hi - lo
    scratch = np.empty(n, np.int32)
    cell[0, :, lo:hi] = 0.0
    hidden[0, :, lo:hi] = 0.0
    for t in range(steps):
        for j in range(width):
            a, z = act[t, j, lo:hi], zx[t, j, lo:hi]
            for b in range(n):
                a[b] = z[b]
            if t > 0:
                for k in range(units):
                    wkj = w_h[k, j]
                    h = hidden[t, k, lo:hi]
                    for b in range(n):
                        a[b] += h[b] * wkj
            sigmoid(a, scratch)
        for k in range(units):
            gi, gf = act[t, k, lo:hi], act[t, units + k, lo:hi]
            gg, go = act[t, 2 * units + k, lo:hi], act[t, 3 * units + k, lo:hi]
            c_prev, c, s, h = cell[t, k, lo:hi], cell[t + 1, k, lo:hi], sig_cell[t, k, lo:hi], hidden[t + 1, k, lo:hi]
            for b in range(n):
                c[b] = gf[b] * c_prev[b] + gi[b] * gg[b]
                s[b] = c[b]
            sigmoid(s, scratch)
            for b in range(n):
                h[b] = go[b] * s[b]


@njit(nogil=True, cache=True, fastmath={"reassoc", "contract"})
def _backward(d_hidden, w_h, act, cell, sig_cell, hidden, d_z, d_w_h, lo, hi, one):
    """Back through time for samples lo:hi: d_hidden (T, H, B) → d_z (T, 4H, B); adds into d_w_h."""
    steps, width, _ = act.shape
    units = width // 4
    n = hi - lo
    dh_next = np.zeros((units, n), act.dtype)
    dc_next = np.zeros((units, n), act.dtype)
    for t in range(steps - 1, -1, -1):
        for k in range(units):
            gi, gf = act[t, k, lo:hi], act[t, units + k, lo:hi]
            gg, go = act[t, 2 * units + k, lo:hi], act[t, 3 * units + k, lo:hi]
            s, c_prev, dh_in = sig_cell[t, k, lo:hi], cell[t, k, lo:hi], d_hidden[t, k, lo:hi]
            dzi, dzf = d_z[t, k, lo:hi], d_z[t, units + k, lo:hi]
            dzg, dzo = d_z[t, 2 * units + k, lo:hi], d_z[t, 3 * units + k, lo:hi]
            dhn, dcn = dh_next[k], dc_next[k]
            for b in range(n):
                i, f, g, o, sb = gi[b], gf[b], gg[b], go[b], s[b]
                dh = dh_in[b] + dhn[b]
                dc = dcn[b] + dh * o * sb * (one - sb)
                dzi[b] = dc * g * i * (one - i)
                dzf[b] = dc * c_prev[b] * f * (one - f)
                dzg[b] = dc * i * g * (one - g)
                dzo[b] = dh * sb * o * (one - o)
                dcn[b] = dc * f
        if t == 0:
            break
        for k in range(units):
            dhn, h = dh_next[k], hidden[t, k, lo:hi]
            for b in range(n):
                dhn[b] = 0.0
            for j in range(width):
                wkj = w_h[k, j]
                dz = d_z[t, j, lo:hi]
                acc = one - one
                for b in range(n):
                    dhn[b] += dz[b] * wkj
                    acc += h[b] * dz[b]
                d_w_h[k, j] += acc


_pool: tuple[int, ThreadPoolExecutor] | None = None  # (pid, pool): a forked child makes its own
_pool_lock = threading.Lock()


_threads = threading.local()


def recurrence_threads(n: int | None):
    """Within ``with recurrence_threads(n):`` the recurrence splits its batch across ``n`` threads
    (otherwise across torch's intra-op thread count)."""
    return _RecurrenceThreads(n)


class _RecurrenceThreads:
    def __init__(self, n: int | None):
        self.n = n

    def __enter__(self):
        self.before = getattr(_threads, "n", None)
        _threads.n = self.n
        return self

    def __exit__(self, *exc):
        _threads.n = self.before


def _chunks(batch: int) -> list[tuple[int, int]]:
    n = max(1, min(getattr(_threads, "n", None) or torch.get_num_threads(), batch))
    edges = [round(i * batch / n) for i in range(n + 1)]
    return [(lo, hi) for lo, hi in zip(edges[:-1], edges[1:]) if hi > lo]


def _in_threads(fn, chunks: list[tuple[int, int]], *args) -> list:
    """``fn(lo, hi, *args)`` for every chunk, the first on this thread and the rest on the pool."""
    global _pool
    if len(chunks) == 1:
        return [fn(*chunks[0], *args)]
    with _pool_lock:
        if _pool is None or _pool[0] != os.getpid() or _pool[1]._max_workers < len(chunks) - 1:
            _pool = (os.getpid(), ThreadPoolExecutor(max_workers=len(chunks) - 1, thread_name_prefix="gse-lstm"))
        pool = _pool[1]
    futures = [pool.submit(fn, lo, hi, *args) for lo, hi in chunks[1:]]
    first = fn(*chunks[0], *args)
    return [first] + [f.result() for f in futures]


class _Recurrence(torch.autograd.Function):
    """h_t of the all-sigmoid LSTM from the precomputed input projection, time-major with the
    batch innermost (so the compiled loops run along contiguous samples).

    zx: (T, 4H, B) = W_xᵀ·x_t + b for every step; w_h: (H, 4H). Returns h: (T, H, B).
    """

    @staticmethod
    def forward(ctx, zx: torch.Tensor, w_h: torch.Tensor) -> torch.Tensor:
        steps, width, batch = zx.shape
        units = width // 4
        zx = zx.detach().contiguous()
        w = w_h.detach().contiguous()
        act = torch.empty_like(zx)
        cell = zx.new_empty(steps + 1, units, batch)
        hidden = zx.new_empty(steps + 1, units, batch)
        sig_cell = zx.new_empty(steps, units, batch)
        arrays = [t.numpy() for t in (zx, w, act, cell, sig_cell, hidden)]
        sigmoid = _sigmoid_f32 if zx.dtype == torch.float32 else _sigmoid_f64
        _in_threads(lambda lo, hi: _forward(*arrays, lo, hi, sigmoid), _chunks(batch))
        ctx.save_for_backward(act, cell, sig_cell, hidden, w)
        return hidden[1:]

    @staticmethod
    def backward(ctx, d_hidden: torch.Tensor):
        act, cell, sig_cell, hidden, w = ctx.saved_tensors
        d_hidden = d_hidden.detach().contiguous()
        d_z = torch.empty_like(act)
        chunks = _chunks(act.shape[2])
        d_w = w.new_zeros(len(chunks), *w.shape)
        arrays = [t.numpy() for t in (d_hidden, w, act, cell, sig_cell, hidden, d_z)]
        one = np.float32(1.0) if act.dtype == torch.float32 else np.float64(1.0)
        _in_threads(lambda lo, hi: _backward(*arrays, d_w[chunks.index((lo, hi))].numpy(), lo, hi, one), chunks)
        return d_z, d_w.sum(0)


class SigmoidLSTM(nn.Module):
    """Keras ``LSTM(units, activation="sigmoid", return_sequences=True)``: one bias, gates i, f, c, o."""

    def __init__(self, n_in: int, units: int = UNITS):
        super().__init__()
        self.n_in, self.units = n_in, units
        self.kernel = nn.Parameter(torch.empty(n_in, 4 * units))
        self.recurrent_kernel = nn.Parameter(torch.empty(units, 4 * units))
        self.bias = nn.Parameter(torch.empty(4 * units))
        self.reset_parameters()

    def reset_parameters(self) -> None:
        # Keras defaults: glorot_uniform kernel, orthogonal recurrent kernel, unit forget bias
        limit = math.sqrt(6.0 / (self.n_in + 4 * self.units))
        with torch.no_grad():
            self.kernel.uniform_(-limit, limit)
            nn.init.orthogonal_(self.recurrent_kernel)
            self.bias.zero_()
            self.bias[self.units:2 * self.units] = 1.0

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """x: (batch, steps, n_in) → hidden states (steps, batch, units), time-major."""
        if (torch.is_grad_enabled() and not torch.jit.is_tracing() and not torch.onnx.is_in_onnx_export()
                and x.device.type == "cpu" and x.dtype in (torch.float32, torch.float64)):
            zx = torch.matmul(self.kernel.t(), x.permute(1, 2, 0)) + self.bias[:, None]  # (steps, 4H, batch)
            return _Recurrence.apply(zx, self.recurrent_kernel).transpose(1, 2)
        return self.reference(torch.matmul(x.transpose(0, 1), self.kernel) + self.bias)

    def reference(self, zx: torch.Tensor) -> torch.Tensor:
        """The plain-op recurrence (what export traces and what tests check the fast path against)."""
        u = self.units
        h = zx.new_zeros(zx.shape[1], u)
        c = zx.new_zeros(zx.shape[1], u)
        out = []
        for t in range(zx.shape[0]):
            a = torch.sigmoid(zx[t] + h @ self.recurrent_kernel)
            c = a[:, u:2 * u] * c + a[:, :u] * a[:, 2 * u:3 * u]
            h = a[:, 3 * u:] * torch.sigmoid(c)
            out.append(h)
        return torch.stack(out)


def _glorot_dense(n_in: int, n_out: int) -> nn.Linear:
    layer = nn.Linear(n_in, n_out)
    limit = math.sqrt(6.0 / (n_in + n_out))
    with torch.no_grad():
        layer.weight.uniform_(-limit, limit)
        layer.bias.zero_()
    return layer


class _OSLNet(nn.Module):
    kind: str = ""
    inputs: tuple[str, ...] = ()
    outputs: tuple[str, ...] = ()

    def __init__(self):
        super().__init__()
        n_in, n_out = len(self.inputs), len(self.outputs)
        self.noise = GaussianNoise(NOISE_SIGMA)
        self.lstm = SigmoidLSTM(n_in, UNITS)
        self.time_distributed = _glorot_dense(UNITS, 2)
        self.dense1 = _glorot_dense(2 * WINDOW, 30)
        self.dense2 = _glorot_dense(30, 10)
        self.head = _glorot_dense(10, n_out)

    @property
    def n_in(self) -> int:
        return len(self.inputs)

    @property
    def n_out(self) -> int:
        return len(self.outputs)

    def forward(self, window: torch.Tensor) -> torch.Tensor:
        """window: (batch, 50, n_in) in eq.-6 units → (batch, n_out) in [0, 1]."""
        if window.dim() != 3 or window.shape[1] != WINDOW or window.shape[2] != self.n_in:
            raise ModelError(
                f"{self.kind} network takes windows of shape (batch, {WINDOW}, {self.n_in}) "
                f"({WINDOW} samples = 250 ms at 200 Hz of {', '.join(self.inputs)}); got {tuple(window.shape)}")
        h = self.lstm(self.noise(window))
        per_step = torch.sigmoid(self.time_distributed(h))  # (steps, batch, 2)
        flat = per_step.transpose(0, 1).flatten(1)
        z = torch.sigmoid(self.dense1(flat))
        z = torch.sigmoid(self.dense2(z))
        return torch.sigmoid(self.head(z))

    def trainable_parameters(self) -> int:
        return sum(p.numel() for p in self.parameters() if p.requires_grad)


class EquilibriumNet(_OSLNet):
    """(F_z, θ_thigh) windows → knee and ankle angle 100 ms ahead, eq.-6 units."""

    kind = "equilibrium"
    inputs, outputs = NETWORK_CHANNELS["equilibrium"]


class ImpedanceNet(_OSLNet):
    """(F_z, θ_thigh, θ_knee, θ_ankle) windows → k_knee, k_ankle, b_knee, b_ankle at t, in [0, 1]."""

    kind = "impedance"
    inputs, outputs = NETWORK_CHANNELS["impedance"]


NETWORKS = {"equilibrium": EquilibriumNet, "impedance": ImpedanceNet}
