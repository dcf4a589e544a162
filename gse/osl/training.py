"""Training the two networks on benchmark trials (paper section II-D-2), scikit-learn style.

``EquilibriumModel(epochs=50, ...).fit(trials, holdout_subjects=["AB06"])`` converts the trials
(percentiles fitted on the training subjects only), cuts 50-sample windows, and trains with the
paper's recipe: each epoch the training subjects' windows are shuffled and split 7:3 into
training and validation windows. Subjects named in ``holdout_subjects`` are never trained on; their
loss is reported each epoch and :func:`gse.osl.evaluate` scores them. Learned state ends in ``_``.
"""

from __future__ import annotations

import contextlib
import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterable, Sequence

import numpy as np
import torch

import gse
from gse.errors import GaitDataError, ModelError
from gse.osl.conversion import ConvertedTrial, Normalization, OSLSignals, osl_signals
from gse.osl.networks import NETWORKS, WINDOW, EquilibriumNet, ImpedanceNet, _OSLNet, recurrence_threads
from gse.recording import Recording

Progress = Callable[[int, int, float, float], None]
ShouldStop = Callable[[], bool]
_POLL_EVERY_BATCHES = 50
_EVAL_CHUNK = 16384


class Cancelled(ModelError):
    """The caller's ``should_stop()`` asked a training or bypass run to stop; nothing was kept."""


@contextlib.contextmanager
def torch_threads(n: int | None):
    """Run with ``n`` intra-op threads, restoring the previous setting afterwards."""
    if not n:
        yield
        return
    before = torch.get_num_threads()
    torch.set_num_threads(int(n))
    try:
        yield
    finally:
        torch.set_num_threads(before)


@dataclass
class TrialPrediction:
    """Network outputs and their benchmark targets for one trial, in physical units.

    ``index`` are the 200 Hz sample indices t the windows end at; ``predicted[name][i]`` is the
    output for the window ending at ``index[i]`` and ``target[name][i]`` what the benchmark says
    (for the equilibrium angles, the converted angle 20 samples later).
    """

    subject: str
    trial: str
    index: np.ndarray
    time_s: np.ndarray
    predicted: dict[str, np.ndarray]
    target: dict[str, np.ndarray]
    heel_strikes: np.ndarray


class _WindowSet:
    """All windows of some converted trials, kept as one series plus window start offsets."""

    def __init__(self, trials: Sequence[ConvertedTrial], columns: list[int], horizon: int, targets: str):
        series, starts, ys = [], [], []
        offset = 0
        for ct in trials:
            n = ct.inputs.shape[0]
            ends = np.arange(WINDOW - 1, n - horizon)
            if len(ends) == 0:
                raise ModelError(f"trial {ct.subject}/{ct.trial} has {n} samples at 200 Hz; one window "
                                 f"needs {WINDOW} (250 ms){' plus the 20-sample horizon' if horizon else ''}")
            series.append(ct.inputs[:, columns])
            starts.append(offset + ends - (WINDOW - 1))
            ys.append((ct.angles if targets == "angles" else ct.impedance)[ends + horizon])
            offset += n
        self.series = torch.from_numpy(np.concatenate(series).astype(np.float32)) if series else torch.zeros(0, len(columns))
        self.starts = np.concatenate(starts) if starts else np.zeros(0, dtype=int)
        self.targets = torch.from_numpy(np.concatenate(ys).astype(np.float32)) if ys else torch.zeros(0, 1)
        self._steps = torch.arange(WINDOW)

    def __len__(self) -> int:
        return len(self.starts)

    def batch(self, rows: np.ndarray) -> tuple[torch.Tensor, torch.Tensor]:
        idx = torch.from_numpy(self.starts[rows])[:, None] + self._steps
        return self.series[idx], self.targets[torch.from_numpy(rows)]


def _select_trials(trials: Sequence[Recording], subjects, holdout_subjects) -> tuple[list, list]:
    if not trials:
        raise ModelError("no benchmark trials given")
    by_subject: dict[str, list[Recording]] = {}
    for rec in trials:
        code = rec.meta.get("subject")
        if not code:
            raise GaitDataError("a benchmark trial names no subject (meta['subject'])", source=rec.meta.get("trial"))
        by_subject.setdefault(str(code), []).append(rec)
    present = sorted(by_subject)
    holdout = sorted(set(holdout_subjects or ()))
    wanted = sorted(set(subjects)) if subjects else [s for s in present if s not in holdout]
    missing = [s for s in holdout + wanted if s not in by_subject]
    if missing:
        raise ModelError(f"subject(s) {', '.join(sorted(set(missing)))} are not in the benchmark "
                         f"(it has {', '.join(present)})")
    overlap = set(wanted) & set(holdout)
    if overlap:
        raise ModelError(f"subject(s) {', '.join(sorted(overlap))} are both training and held-out subjects")
    if not wanted:
        raise ModelError("no training subjects left after the hold-out")
    return ([r for s in wanted for r in by_subject[s]], [r for s in holdout for r in by_subject[s]])


class _OSLModel:
    kind = ""
    _net_class: type[_OSLNet] = _OSLNet
    _columns: list[int] = []
    _horizon = 0
    _targets = ""

    def __init__(self, epochs: int = 50, batch_size: int = 256, learning_rate: float = 1e-3,
                 validation_fraction: float = 0.3, max_windows: int | None = None,
                 early_stopping_patience: int | None = None, seed: int = 0, n_threads: int | None = 1):
        self.epochs = epochs
        self.batch_size = batch_size
        self.learning_rate = learning_rate
        self.validation_fraction = validation_fraction
        self.max_windows = max_windows
        self.early_stopping_patience = early_stopping_patience
        self.seed = seed
        self.n_threads = n_threads

    # -------------------------------------------------------------------- hyper-parameters

    def get_params(self) -> dict:
        return {"epochs": self.epochs, "batch_size": self.batch_size, "learning_rate": self.learning_rate,
                "validation_fraction": self.validation_fraction, "max_windows": self.max_windows,
                "early_stopping_patience": self.early_stopping_patience, "seed": self.seed,
                "n_threads": self.n_threads, "optimizer": self._optimizer_name}

    def _check_params(self) -> None:
        if not (isinstance(self.epochs, int) and self.epochs >= 1):
            raise ModelError(f"epochs must be a positive integer, got {self.epochs!r}")
        if not (isinstance(self.batch_size, int) and self.batch_size >= 1):
            raise ModelError(f"batch_size must be a positive integer, got {self.batch_size!r}")
        if not (self.learning_rate > 0):
            raise ModelError(f"learning_rate must be positive, got {self.learning_rate!r}")
        if not (0 < self.validation_fraction < 1):
            raise ModelError(f"validation_fraction must lie in (0, 1), got {self.validation_fraction!r}")
        if self.max_windows is not None and self.max_windows < 2:
            raise ModelError(f"max_windows must be at least 2, got {self.max_windows!r}")

    _optimizer_name = ""

    def _optimizer(self, params) -> torch.optim.Optimizer:
        raise NotImplementedError

    # -------------------------------------------------------------------- learning

    def fit(self, trials: Sequence[Recording], *, subjects: Iterable[str] | None = None,
            holdout_subjects: Iterable[str] = (), progress: Progress | None = None,
            should_stop: ShouldStop | None = None) -> "_OSLModel":
        """Learn from benchmark trials; ``progress(epoch, n_epochs, train_loss, val_loss)`` after each epoch.

        ``should_stop()`` is polled every 50 batches and after each epoch; when it answers true the
        run raises :class:`Cancelled`. On any error the model keeps no learned state.
        """
        self._check_params()
        train_recs, holdout_recs = _select_trials(trials, subjects, holdout_subjects)
        train_signals = [osl_signals(r) for r in train_recs]
        holdout_signals = [osl_signals(r) for r in holdout_recs]
        norm = Normalization.fit(train_signals)
        train_set = _WindowSet([norm.apply(s) for s in train_signals], self._columns, self._horizon, self._targets)
        holdout_set = (_WindowSet([norm.apply(s) for s in holdout_signals], self._columns, self._horizon,
                                  self._targets) if holdout_signals else None)

        rng = np.random.default_rng(self.seed)
        pool = np.arange(len(train_set))
        if self.max_windows is not None and len(pool) > self.max_windows:
            pool = np.sort(rng.choice(pool, self.max_windows, replace=False))
        holdout_rows = np.arange(len(holdout_set)) if holdout_set is not None else None
        if holdout_rows is not None and self.max_windows is not None and len(holdout_rows) > self.max_windows:
            holdout_rows = np.sort(rng.choice(holdout_rows, self.max_windows, replace=False))
        n_val = int(round(len(pool) * self.validation_fraction))
        if n_val < 1 or len(pool) - n_val < 1:
            raise ModelError(f"{len(pool)} windows are too few for a {self.validation_fraction:.0%} validation split")

        history = {"train": [], "val": [], "holdout": []}
        started = time.perf_counter()
        trained_windows = 0
        train_seconds = 0.0
        # n threads: the recurrence (most of a step) splits each batch across n threads of its own;
        # torch's own ops are small here and stay on one (its OpenMP team only waits on a busy machine).
        with torch_threads(1 if self.n_threads else None), recurrence_threads(self.n_threads), \
                torch.random.fork_rng(devices=[]):
            torch.manual_seed(self.seed)
            net = self._net_class()
            optimizer = self._optimizer(net.parameters())
            best = (np.inf, None, 0)
            for epoch in range(1, self.epochs + 1):
                order = rng.permutation(pool)
                fit_rows, val_rows = order[n_val:], order[:n_val]
                net.train()
                t0 = time.perf_counter()
                total, count = 0.0, 0
                for b, lo in enumerate(range(0, len(fit_rows), self.batch_size)):
                    if should_stop is not None and b % _POLL_EVERY_BATCHES == _POLL_EVERY_BATCHES - 1 and should_stop():
                        raise Cancelled(f"{self.kind} training cancelled in epoch {epoch}")
                    x, y = train_set.batch(fit_rows[lo:lo + self.batch_size])
                    optimizer.zero_grad(set_to_none=True)
                    loss = torch.nn.functional.mse_loss(net(x), y)
                    loss.backward()
                    optimizer.step()
                    total += loss.item() * len(y)
                    count += len(y)
                train_seconds += time.perf_counter() - t0
                trained_windows += count
                if not np.isfinite(total):
                    raise ModelError(f"{self.kind} training diverged in epoch {epoch} (non-finite loss)")
                val_loss = _mean_loss(net, train_set, val_rows)
                history["train"].append(total / count)
                history["val"].append(val_loss)
                if holdout_set is not None:
                    history["holdout"].append(_mean_loss(net, holdout_set, holdout_rows))
                if progress is not None:
                    progress(epoch, self.epochs, total / count, val_loss)
                if should_stop is not None and should_stop():
                    raise Cancelled(f"{self.kind} training cancelled after epoch {epoch}")
                if val_loss < best[0]:
                    best = (val_loss, {k: v.clone() for k, v in net.state_dict().items()}, epoch)
                elif (self.early_stopping_patience is not None
                      and epoch - best[2] >= self.early_stopping_patience):
                    break
            if self.early_stopping_patience is not None and best[1] is not None:
                net.load_state_dict(best[1])
        net.eval()

        self.net_ = net
        self.normalization_ = norm
        self.history_ = history
        self.epochs_run_ = len(history["train"])
        self.best_epoch_ = best[2]
        self.lineage_ = {"subjects": sorted({s.subject for s in train_signals}),
                         "holdout_subjects": sorted({s.subject for s in holdout_signals}),
                         "trials": [f"{s.subject}/{s.trial}" for s in train_signals],
                         "holdout_trials": [f"{s.subject}/{s.trial}" for s in holdout_signals]}
        self.n_windows_ = {"train": int(len(pool) - n_val), "val": int(n_val),
                           "holdout": int(len(holdout_rows)) if holdout_rows is not None else 0}
        self.training_time_s_ = time.perf_counter() - started
        self.windows_per_s_ = trained_windows / train_seconds if train_seconds > 0 else float("nan")
        self.code_version_ = gse.code_version()
        return self

    # -------------------------------------------------------------------- using

    def _check_fitted(self) -> None:
        if not hasattr(self, "net_"):
            raise ModelError(f"this {self.kind} model is not trained yet (call fit or load)")

    @property
    def outputs(self) -> tuple[str, ...]:
        return self._net_class.outputs

    @property
    def trainable_parameters(self) -> int:
        return self._net_class().trainable_parameters()

    def predict_windows(self, windows: np.ndarray) -> np.ndarray:
        """(n, 50, n_in) eq.-6 windows → (n, n_out) network outputs in [0, 1]."""
        self._check_fitted()
        x = torch.as_tensor(np.asarray(windows, dtype=np.float32))
        with torch.no_grad():
            return torch.cat([self.net_(x[i:i + _EVAL_CHUNK]) for i in range(0, max(len(x), 1), _EVAL_CHUNK)]).numpy()

    def predict(self, trials: Sequence[Recording | OSLSignals]) -> list[TrialPrediction]:
        """Every window of every trial through the network, with the benchmark's targets beside it."""
        self._check_fitted()
        norm = self.normalization_
        out = []
        for item in trials:
            signals = item if isinstance(item, OSLSignals) else osl_signals(item)
            ct = norm.apply(signals)
            ws = _WindowSet([ct], self._columns, self._horizon, self._targets)
            with torch.no_grad():
                y = torch.cat([self.net_(ws.batch(np.arange(i, min(i + _EVAL_CHUNK, len(ws))))[0])
                               for i in range(0, len(ws), _EVAL_CHUNK)]).numpy()
            index = ws.starts + WINDOW - 1
            target = ws.targets.numpy()
            out.append(TrialPrediction(
                subject=signals.subject, trial=signals.trial, index=index, time_s=signals.time_s[index],
                predicted={n: norm.to_physical(n, y[:, j]) for j, n in enumerate(self.outputs)},
                target={n: norm.to_physical(n, target[:, j]) for j, n in enumerate(self.outputs)},
                heel_strikes=signals.heel_strikes))
        return out

    # -------------------------------------------------------------------- persistence

    def describe(self) -> dict:
        """The model record: kind, parameter count, lineage, hyper-parameters, losses, code version."""
        self._check_fitted()
        return {"kind": self.kind, "architecture": type(self.net_).__name__,
                "trainable_parameters": self.net_.trainable_parameters(), "inputs": list(self.net_.inputs),
                "outputs": list(self.outputs), "hyperparameters": self.get_params(), "lineage": self.lineage_,
                "loss": self.history_, "epochs_run": self.epochs_run_, "best_epoch": self.best_epoch_,
                "n_windows": self.n_windows_, "windows_per_s": _finite_or_none(self.windows_per_s_),
                "training_time_s": _finite_or_none(self.training_time_s_), "code_version": self.code_version_}

    def save(self, directory: str | Path) -> dict[str, Path]:
        """Write ``weights.pt``, ``normalization.json`` and ``model.json``; returns their paths."""
        self._check_fitted()
        d = Path(directory)
        d.mkdir(parents=True, exist_ok=True)
        paths = {"weights": d / "weights.pt", "normalization": d / "normalization.json", "model": d / "model.json"}
        torch.save(self.net_.state_dict(), paths["weights"])
        self.normalization_.save(paths["normalization"])
        paths["model"].write_text(json.dumps(self.describe(), indent=2))
        return paths


def _finite_or_none(x):
    return float(x) if x is not None and np.isfinite(x) else None


def _mean_loss(net: _OSLNet, data: _WindowSet, rows: np.ndarray) -> float:
    net.eval()
    total = 0.0
    with torch.no_grad():
        for lo in range(0, len(rows), _EVAL_CHUNK):
            x, y = data.batch(rows[lo:lo + _EVAL_CHUNK])
            total += float(torch.nn.functional.mse_loss(net(x), y, reduction="sum")) / y.shape[1]
    net.train()
    return total / max(len(rows), 1)


class EquilibriumModel(_OSLModel):
    """Knee and ankle equilibrium angles from (F_z, θ_thigh); Adam, lr 1e-3 by default."""

    kind = "equilibrium"
    _net_class = EquilibriumNet
    _columns = [0, 1]
    _horizon = 20
    _targets = "angles"
    _optimizer_name = "adam"

    def _optimizer(self, params):
        return torch.optim.Adam(params, lr=self.learning_rate, eps=1e-7)  # Keras' epsilon


class ImpedanceModel(_OSLModel):
    """Knee and ankle stiffness and damping from (F_z, θ_thigh, θ_knee, θ_ankle); RMSprop, lr 1e-3."""

    kind = "impedance"
    _net_class = ImpedanceNet
    _columns = [0, 1, 2, 3]
    _horizon = 0
    _targets = "impedance"
    _optimizer_name = "rmsprop"

    def _optimizer(self, params):
        return torch.optim.RMSprop(params, lr=self.learning_rate, alpha=0.9, eps=1e-7)  # Keras' rho, epsilon


MODELS = {"equilibrium": EquilibriumModel, "impedance": ImpedanceModel}


def load_model(directory: str | Path) -> EquilibriumModel | ImpedanceModel:
    """A model written by ``save``: its kind, weights, normalisation and record."""
    d = Path(directory)
    try:
        record = json.loads((d / "model.json").read_text())
        kind = record["kind"]
        model = MODELS[kind](**{k: v for k, v in record["hyperparameters"].items() if k != "optimizer"})
        net = NETWORKS[kind]()
        net.load_state_dict(torch.load(d / "weights.pt", weights_only=True))
    except (OSError, KeyError, ValueError, RuntimeError) as exc:
        raise ModelError(f"{d} does not hold a usable OSL model ({exc})") from exc
    net.eval()
    model.net_ = net
    model.normalization_ = Normalization.load(d / "normalization.json")
    model.history_ = record["loss"]
    model.epochs_run_ = record["epochs_run"]
    model.best_epoch_ = record.get("best_epoch", model.epochs_run_)
    model.lineage_ = record["lineage"]
    model.n_windows_ = record.get("n_windows", {})
    model.windows_per_s_ = record.get("windows_per_s") or float("nan")
    model.training_time_s_ = record.get("training_time_s") or float("nan")
    model.code_version_ = record["code_version"]
    return model
