"""OSL-DNN benchmark: training throughput of both networks against Keras measured in the same run, the
streaming predictor's cost, export fidelity.

    python bench/bench_osl.py                 # timing: a few epochs on the full demo benchmark, 1 and 2 threads
    python bench/bench_osl.py --quality 50    # also train 50 epochs, report Pearson and bypass RMSD
    python bench/bench_osl.py --keras-python /path/to/venv/bin/python   # where TensorFlow lives

The data take the service's path: ``gse.synth.write_benchmark`` writes a Camargo tree (10 subjects,
AB06–AB15, at 0.8/1.0/1.2/1.4 m/s, 30 s each) to a temporary folder (``--tree`` keeps it) and
``gse.osl.read_benchmark`` reads it back with ``gse.io``; no ``max_windows``; AB08 and AB09 are held
out. Training windows/s is measured at each thread count of ``--threads`` (default 1 and 2), and beside
it Keras 3 on TensorFlow trains the same architecture (bench/_keras_osl.py: same layers, optimisers,
batch 256, on windows of the same training set) with TensorFlow's intra- and inter-op threads set to
the same count, in a process of its own. TensorFlow is an optional extra (``.[bench-keras]``), never a
dependency: the interpreter is ``--keras-python``, else ``$GSE_BENCH_KERAS_PYTHON``, else this one if it
imports tensorflow; with none the benchmark prints windows/s only and says so. Streaming: eager torch
/ ours per 5 ms step of the predictor, both networks, the same windows, one thread (first target ≥ 5,
later goal ≥ 20). Export fidelity: onnxruntime and TorchScript against eager torch on held-out windows.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(__import__('pathlib').Path(__file__).resolve().parent.parent))
from bench._report import report  # noqa: E402
from gse.osl import EquilibriumModel, ImpedanceModel, StreamingPredictor, evaluate, osl_signals
from gse.osl.bypass import PAPER_RMSD_DEG, bypass
from gse.osl.evaluation import PAPER_PEARSON
from gse.osl.training import torch_threads

KERAS_SCRIPT = Path(__file__).resolve().parent / "_keras_osl.py"
SPEEDS = (0.8, 1.0, 1.2, 1.4)
HOLDOUT = ("AB08", "AB09")


def demo_benchmark(n_subjects: int = 10, duration_s: float = 30.0, seed: int = 0, root: str | None = None):
    """The demo benchmark through the service's own data path: ``gse.synth.write_benchmark`` writes a
    Camargo tree (MAT tables, as the published dataset), ``gse.osl.read_benchmark`` reads it back with
    ``gse.io``'s reader. With ``root`` the tree is kept there; otherwise in a temporary folder."""
    from gse.osl import read_benchmark
    from gse.synth import write_benchmark

    if root is not None:
        write_benchmark(root, n_subjects=n_subjects, speeds_mps=SPEEDS, duration_s=duration_s, seed=seed)
        return read_benchmark(root)
    with tempfile.TemporaryDirectory(prefix="gse-osl-bench-") as tmp:
        write_benchmark(tmp, n_subjects=n_subjects, speeds_mps=SPEEDS, duration_s=duration_s, seed=seed)
        return read_benchmark(tmp)


def keras_interpreter(explicit: str | None) -> str | None:
    """The interpreter for the Keras baseline: --keras-python, $GSE_BENCH_KERAS_PYTHON, or this one."""
    for candidate in (explicit, os.environ.get("GSE_BENCH_KERAS_PYTHON")):
        if candidate:
            if not Path(candidate).exists():
                raise SystemExit(f"--keras-python / GSE_BENCH_KERAS_PYTHON: {candidate} does not exist")
            return candidate
    if importlib.util.find_spec("tensorflow") is not None and importlib.util.find_spec("keras") is not None:
        return sys.executable
    return None


def write_keras_windows(trials, n_windows: int, seed: int = 0) -> str:
    """Windows of the training subjects (normalised as ``fit`` does) for the Keras run, as an npz."""
    from gse.osl.conversion import Normalization
    from gse.osl.training import _WindowSet

    train = [osl_signals(r) for r in trials if r.meta["subject"] not in HOLDOUT]
    norm = Normalization.fit(train)
    converted = [norm.apply(s) for s in train]
    rng = np.random.default_rng(seed)
    arrays = {}
    for cls in (EquilibriumModel, ImpedanceModel):
        ws = _WindowSet(converted, cls._columns, cls._horizon, cls._targets)
        rows = np.sort(rng.choice(len(ws), min(n_windows, len(ws)), replace=False))
        x, y = ws.batch(rows)
        arrays[f"x_{cls.kind}"], arrays[f"y_{cls.kind}"] = x.numpy(), y.numpy()
    fd, path = tempfile.mkstemp(prefix="gse-keras-windows-", suffix=".npz")
    os.close(fd)
    np.savez(path, **arrays)
    return path


def run_keras(python: str, data: str, threads: int, epochs: int) -> list[dict]:
    env = {**os.environ, "TF_CPP_MIN_LOG_LEVEL": "2", "CUDA_VISIBLE_DEVICES": ""}
    r = subprocess.run([python, str(KERAS_SCRIPT), "--threads", str(threads), "--data", data, "--epochs", str(epochs)],
                       capture_output=True, text=True, env=env, timeout=3600)
    if r.returncode != 0:
        raise RuntimeError(f"the Keras baseline failed:\n{r.stderr[-3000:]}")
    return [json.loads(line) for line in r.stdout.splitlines() if line.startswith("{")]


def time_streaming(eq, imp, n_steps: int = 2000, n_eager: int = 300) -> tuple[float, float, float]:
    """Seconds per step: ours (push + both nets), eager torch on the same windows; max |Δ| in network units."""
    sp = StreamingPredictor(eq, imp, body_mass_kg=70.0)
    t = np.arange(n_steps) * 0.005
    thigh = -10 - 20 * np.cos(2 * np.pi * t)
    load = 700 * np.clip(np.sin(2 * np.pi * t), 0, None)
    knee = 30 * np.clip(-np.sin(2 * np.pi * t), 0, None)
    ankle = 10 * np.sin(2 * np.pi * t + 1)
    sp.step(thigh[0], load[0], knee[0], ankle[0])  # compile
    start = time.perf_counter()
    for i in range(n_steps):
        sp.step(thigh[i], load[i], knee[i], ankle[i])
    ours = (time.perf_counter() - start) / n_steps
    sp.reset()
    windows, outputs = [], []
    for i in range(n_eager):
        sp.step(thigh[i], load[i], knee[i], ankle[i])
        windows.append(sp.window())
        outputs.append(sp.network_outputs)
    with torch.no_grad():
        start = time.perf_counter()
        eager = []
        for w in windows:
            x = torch.from_numpy(w[None].astype(np.float32))
            eager.append(np.r_[eq.net_(x[:, :, :2])[0].numpy(), imp.net_(x)[0].numpy()])
        eager_s = (time.perf_counter() - start) / n_eager
    diff = float(np.max(np.abs(np.array(eager) - np.array(outputs))))
    return ours, eager_s, diff


def export_diffs(models: dict, trials) -> dict[str, tuple[float, float]]:
    """Max |ONNX − eager| and |TorchScript − eager| per model over held-out windows (network units)."""
    import onnxruntime as ort

    from gse.osl import export

    out = {}
    holdout = [t for t in trials if t.meta["subject"] == HOLDOUT[0]][:1]
    for kind, m in models.items():
        pred = m.predict(holdout)[0]
        ct = m.normalization_.apply(osl_signals(holdout[0]))
        cols = m._columns
        ends = pred.index[::7][:4000]
        windows = np.stack([ct.inputs[e - 49:e + 1, cols] for e in ends]).astype(np.float32)
        with tempfile.TemporaryDirectory() as tmp:
            paths = export(m, tmp)
            session = ort.InferenceSession(str(paths["onnx"]), providers=["CPUExecutionProvider"])
            onnx_out = session.run(None, {"window": windows})[0]
            scripted = torch.jit.load(str(paths["torchscript"]))
            with torch.no_grad():
                eager = m.net_(torch.from_numpy(windows)).numpy()
                ts = scripted(torch.from_numpy(windows)).numpy()
        out[kind] = (float(np.abs(onnx_out - eager).max()), float(np.abs(ts - eager).max()))
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--epochs", type=int, default=3, help="epochs of the timed training run")
    ap.add_argument("--quality", type=int, default=0, help="also train this many epochs and report fit and bypass")
    ap.add_argument("--threads", default="1,2", help="thread counts of the timed training, comma-separated")
    ap.add_argument("--repeats", type=int, default=2, help="rounds of ours and Keras, alternating; the best counts")
    ap.add_argument("--max-windows", type=int, help="train on this many windows per epoch (default: all)")
    ap.add_argument("--keras-python", help="a Python interpreter that imports tensorflow and keras")
    ap.add_argument("--keras-windows", type=int, default=40_000, help="windows per Keras epoch")
    ap.add_argument("--keras-epochs", type=int, default=2, help="timed Keras epochs (after one untimed)")
    ap.add_argument("--save", help="write the --quality models under this folder")
    ap.add_argument("--tree", help="keep the written benchmark tree in this folder")
    args = ap.parse_args()

    start = time.perf_counter()
    trials = demo_benchmark(root=args.tree)
    print(f"benchmark: {len(trials)} trials, {len({t.meta['subject'] for t in trials})} subjects, speeds {SPEEDS}, "
          f"written by gse.synth.write_benchmark and read by gse.io in {time.perf_counter() - start:.1f} s; "
          f"held out {', '.join(HOLDOUT)}")
    keras_python = keras_interpreter(args.keras_python)
    keras_data = None
    if keras_python is None:
        print("TensorFlow/Keras not found (no --keras-python, no $GSE_BENCH_KERAS_PYTHON, and this interpreter "
              "does not import tensorflow): training windows/s only, no Keras ratio")
    else:
        keras_data = write_keras_windows(trials, args.keras_windows)
        print(f"Keras baseline: {keras_python}, {args.keras_windows} windows of the same training set per network")
    threads = [int(n) for n in str(args.threads).split(",")]
    models = {}
    for cls in (EquilibriumModel, ImpedanceModel):  # compile / load the compiled kernels, untimed (as Keras' first epoch)
        cls(epochs=1, max_windows=2000).fit(trials, holdout_subjects=HOLDOUT)
    best_ours: dict = {}
    best_keras: dict = {}
    try:
        # ours and Keras alternate, each thread count in turn, --repeats times; the best of each
        # counts (on a shared machine the best slice is the least disturbed one)
        for rep in range(args.repeats):
            for n in threads:
                print(f"torch threads {n} (round {rep + 1} of {args.repeats})")
                for cls in (EquilibriumModel, ImpedanceModel):
                    m = cls(epochs=args.epochs, n_threads=n, max_windows=args.max_windows).fit(
                        trials, holdout_subjects=HOLDOUT)
                    if n == threads[0]:
                        models[m.kind] = m
                    print(f"train {m.kind:11s}: {m.n_windows_['train']} training windows, "
                          f"{m.windows_per_s_:8.0f} windows/s; {m.trainable_parameters} parameters; {n} thread(s)")
                    best_ours[(m.kind, n)] = max(best_ours.get((m.kind, n), 0.0), m.windows_per_s_)
                if keras_data is not None:
                    for row in run_keras(keras_python, keras_data, n, args.keras_epochs):
                        print(f"keras {row['kind']:11s}: {row['windows_per_s']:8.0f} windows/s ({row['parameters']} "
                              f"parameters, Keras {row['keras']} on TensorFlow {row['tensorflow']}, {n} thread(s))")
                        key = (row["kind"], n)
                        if row["windows_per_s"] > best_keras.get(key, {}).get("windows_per_s", 0.0):
                            best_keras[key] = row
        for (kind, n), ours in best_ours.items():
            report(f"osl.{kind}.training_windows_per_s.{n}t", ours, unit="windows/s", better="higher", target=None,
                   detail=f"{n} thread(s), best of {args.repeats} x {args.epochs} epoch(s)")
            row = best_keras.get((kind, n))
            if row is None:
                continue
            ratio = ours / row["windows_per_s"]
            print(f"{kind} at {n} thread(s): ours {ours:.0f} / Keras {row['windows_per_s']:.0f} windows/s = "
                  f"{ratio:.2f} (target >= 1.5, goal >= 4)")
            report(f"osl.{kind}.training_vs_keras.{n}t", ratio, target=1.5, later=4.0, better="higher",
                   detail=f"{n} thread(s): ours {ours:.0f} windows/s / Keras {row['keras']} (TF {row['tensorflow']}) "
                          f"{row['windows_per_s']:.0f} windows/s, best of {args.repeats} each, this run")
    finally:
        if keras_data is not None:
            os.unlink(keras_data)

    with torch_threads(1):  # the same threads for eager torch as for ours
        ours, eager, diff = time_streaming(models["equilibrium"], models["impedance"])
    print(f"streaming step, both nets: ours {ours * 1e6:.1f} us, eager torch {eager * 1e6:.0f} us, "
          f"ratio {eager / ours:.1f} (target >= 5, goal >= 20); max |diff| {diff:.1e}")
    report("osl.streaming_eager_over_ours", eager / ours, target=5.0, later=20.0, better="higher",
           detail=f"one 5 ms step, both nets: eager torch {eager * 1e6:.0f} us, ours {ours * 1e6:.1f} us, "
                  f"max |diff| {diff:.1e}")
    for kind, (d_onnx, d_ts) in export_diffs(models, trials).items():
        print(f"export {kind:11s}: max |onnxruntime - eager| {d_onnx:.1e}, |TorchScript - eager| {d_ts:.1e}")

    if args.quality:
        for cls in (EquilibriumModel, ImpedanceModel):
            m = cls(epochs=args.quality, n_threads=threads[0]).fit(trials, holdout_subjects=HOLDOUT)
            models[m.kind] = m
            if args.save:
                m.save(f"{args.save}/{m.kind}")
            ev = evaluate(m, trials)
            print(f"{m.kind} after {m.epochs_run_} epochs ({m.training_time_s_:.0f} s, "
                  f"{m.windows_per_s_:.0f} windows/s):")
            for name in m.outputs:
                print(f"  {name:15s} Pearson train {ev.pearson['train'][name]:.3f}  held-out "
                      f"{ev.pearson['holdout'][name]:.3f}  paper {PAPER_PEARSON[name]:.2f}")
        trial = next(t for t in trials if t.meta["subject"] == HOLDOUT[0] and abs(t.meta["speed_mps"] - 1.0) < 1e-9)
        for step in ("self", "long", "short"):
            r = bypass(models["equilibrium"], models["impedance"], trial, step=step, duration_s=20.0)
            print(f"bypass {step:5s} (x{r.amplitude_factor}) RMSD deg: "
                  + "  ".join(f"{k} {v:5.2f} (paper {'/'.join(f'{p:.2f}' for p in PAPER_RMSD_DEG[k])})"
                              for k, v in r.rmsd_deg.items())
                  + f"  [{r.wall_time_s:.1f} s wall for {r.simulated_time_s:.0f} s]")
            print("             vs the 100-ms-ahead equilibrium targets: "
                  + "  ".join(f"{k} {v:5.2f}" for k, v in r.rmsd_vs_equilibrium_deg.items()))


if __name__ == "__main__":
    main()
