"""The two networks: the paper's parameter counts, Keras' all-sigmoid LSTM, the fast training path."""

import numpy as np
import pytest
import torch

from gse.errors import ModelError
from gse.osl import EquilibriumNet, ImpedanceNet
from gse.osl.networks import SigmoidLSTM, _Recurrence


def test_parameter_counts_are_the_papers():
    for net, count in ((EquilibriumNet(), 3904), (ImpedanceNet(), 4006)):
        assert sum(p.numel() for p in net.parameters() if p.requires_grad) == count


def test_cell_is_sigmoid_everywhere_with_one_bias():
    lstm = SigmoidLSTM(n_in=2, units=10)
    with torch.no_grad():
        for p in lstm.parameters():
            p.zero_()
    # all gates σ(0) = 0.5: c1 = 0.5·0 + 0.5·0.5 = 0.25, h1 = 0.5·σ(0.25); c2 = 0.5·0.25 + 0.25 = 0.375
    h = lstm(torch.zeros(1, 2, 2))
    sig = lambda v: 1 / (1 + np.exp(-v))
    np.testing.assert_allclose(h[0, 0].detach().numpy(), 0.5 * sig(0.25), rtol=1e-6)
    np.testing.assert_allclose(h[1, 0].detach().numpy(), 0.5 * sig(0.375), rtol=1e-6)


def test_hand_written_backward_matches_autograd():
    threads = torch.get_num_threads()
    torch.manual_seed(0)
    zx = torch.randn(6, 40, 3, dtype=torch.float64, requires_grad=True)  # (steps, 4H, batch)
    w_h = torch.randn(10, 40, dtype=torch.float64, requires_grad=True)
    assert torch.autograd.gradcheck(lambda a, b: _Recurrence.apply(a, b), (zx, w_h))
    torch.set_num_threads(2)  # the batch split across two threads: each its share, ∂W_h summed
    try:
        assert torch.autograd.gradcheck(lambda a, b: _Recurrence.apply(a, b), (zx, w_h))
    finally:
        torch.set_num_threads(threads)


def test_fast_training_path_gives_the_reference_gradients():
    torch.manual_seed(1)
    net = ImpedanceNet().double().train()
    net.noise.sigma = 0.0
    x = torch.rand(5, 50, 4, dtype=torch.float64)
    fast = torch.autograd.grad(net(x).square().sum(), list(net.parameters()))
    lstm = net.lstm
    original = lstm.forward
    lstm.forward = lambda inp: lstm.reference(torch.matmul(inp.transpose(0, 1), lstm.kernel) + lstm.bias)
    slow = torch.autograd.grad(net(x).square().sum(), list(net.parameters()))
    lstm.forward = original
    for a, b in zip(fast, slow):
        torch.testing.assert_close(a, b, rtol=1e-9, atol=1e-12)


def _reference_forward(lstm):
    return lambda inp: lstm.reference(torch.matmul(inp.transpose(0, 1), lstm.kernel) + lstm.bias)


@pytest.mark.parametrize("threads", [1, 2])
def test_float32_fast_path_gives_the_reference_outputs_and_gradients(threads):
    """In float32 (what training uses; its sigmoid's exp is a vectorised polynomial) the compiled
    recurrence agrees with torch's own ops to float32 rounding, on one thread or two."""
    before = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        torch.manual_seed(3)
        net = ImpedanceNet().train()
        net.noise.sigma = 0.0
        x = torch.rand(257, 50, 4) * 6 - 3  # an odd batch: unequal shares
        fast_out = net(x)
        fast = torch.autograd.grad(fast_out.square().sum(), list(net.parameters()))
        net.lstm.forward = _reference_forward(net.lstm)
        slow_out = net(x)
        slow = torch.autograd.grad(slow_out.square().sum(), list(net.parameters()))
    finally:
        torch.set_num_threads(before)
    torch.testing.assert_close(fast_out, slow_out, rtol=1e-5, atol=1e-6)
    for a, b in zip(fast, slow):
        torch.testing.assert_close(a, b, rtol=1e-4, atol=1e-6 * float(b.abs().max()))


def test_training_losses_match_the_reference_recurrence(trials):
    """Same seed, same data: training through the compiled recurrence gives the losses that
    autograd through the plain torch recurrence gives, epoch by epoch."""
    from gse.osl import EquilibriumModel, ImpedanceModel

    for cls in (EquilibriumModel, ImpedanceModel):
        kw = dict(epochs=3, max_windows=3000, seed=11)
        fast = cls(**kw).fit(trials, holdout_subjects=["AB04"])
        original = SigmoidLSTM.forward
        SigmoidLSTM.forward = lambda self, inp: self.reference(torch.matmul(inp.transpose(0, 1), self.kernel) + self.bias)
        try:
            slow = cls(**kw).fit(trials, holdout_subjects=["AB04"])
        finally:
            SigmoidLSTM.forward = original
        for part in ("train", "val", "holdout"):
            np.testing.assert_allclose(fast.history_[part], slow.history_[part], rtol=2e-4)
        assert fast.history_["train"][0] != fast.history_["train"][-1]  # it did learn


def test_noise_only_while_training():
    net = EquilibriumNet()
    x = torch.full((4, 50, 2), 0.5)
    net.eval()
    with torch.no_grad():
        assert torch.equal(net(x), net(x))
        net.train()
        assert not torch.equal(net(x), net(x))


def test_windows_must_hold_50_samples():
    with pytest.raises(ModelError, match="50"):
        EquilibriumNet()(torch.zeros(2, 30, 2))
    with pytest.raises(ModelError):
        ImpedanceNet()(torch.zeros(2, 50, 2))
