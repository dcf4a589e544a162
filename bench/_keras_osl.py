"""The Keras 3 baseline of the OSL-DNN training benchmark, run by bench/bench_osl.py in a process of
its own (TensorFlow's thread counts are fixed before it starts, and TensorFlow is never a lab
dependency: ``pip install '.[bench-keras]'`` or any interpreter that has it, see --keras-python).

    python bench/_keras_osl.py --threads 1 --data windows.npz

The networks of DESIGN.md: GaussianNoise(0.01) → LSTM(10, activation="sigmoid") → TimeDistributed
Dense(2, sigmoid) → Flatten → Dense(30) → Dense(10) → Dense(n_out), all sigmoid; Adam (equilibrium) and
RMSprop (impedance) at lr 1e-3, MSE, batch 256, on the same windows as ours. Prints one JSON line
per network: windows/s of the best epoch after the first (which compiles), parameter count, versions.
"""

import argparse
import json
import os
import sys
import time


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--threads", type=int, required=True)
    ap.add_argument("--data", required=True, help="npz with x_equilibrium, y_equilibrium, x_impedance, y_impedance")
    ap.add_argument("--epochs", type=int, default=3, help="timed epochs after the first")
    args = ap.parse_args()
    os.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "2")
    os.environ.setdefault("KERAS_BACKEND", "tensorflow")
    import numpy as np
    import tensorflow as tf

    tf.config.threading.set_intra_op_parallelism_threads(args.threads)
    tf.config.threading.set_inter_op_parallelism_threads(args.threads)
    import keras
    from keras import layers

    data = np.load(args.data)
    for kind in ("equilibrium", "impedance"):
        x, y = data[f"x_{kind}"], data[f"y_{kind}"]
        keras.utils.set_random_seed(0)
        model = keras.Sequential([
            keras.Input((x.shape[1], x.shape[2])),
            layers.GaussianNoise(0.01),
            layers.LSTM(10, activation="sigmoid", return_sequences=True),
            layers.TimeDistributed(layers.Dense(2, activation="sigmoid")),
            layers.Flatten(),
            layers.Dense(30, activation="sigmoid"),
            layers.Dense(10, activation="sigmoid"),
            layers.Dense(y.shape[1], activation="sigmoid"),
        ])
        opt = (keras.optimizers.Adam(1e-3, epsilon=1e-7) if kind == "equilibrium"
               else keras.optimizers.RMSprop(1e-3, rho=0.9, epsilon=1e-7))
        model.compile(optimizer=opt, loss="mse")
        times = []

        class Clock(keras.callbacks.Callback):
            def on_epoch_begin(self, epoch, logs=None):
                self.t0 = time.perf_counter()

            def on_epoch_end(self, epoch, logs=None):
                times.append(time.perf_counter() - self.t0)

        model.fit(x, y, batch_size=256, epochs=1 + args.epochs, shuffle=True, verbose=0, callbacks=[Clock()])
        timed = times[1:]
        print(json.dumps({"kind": kind, "threads": args.threads, "windows": int(len(x)),
                          "windows_per_s": len(x) / min(timed),  # the best epoch, as ours is taken
                          "parameters": int(model.count_params()), "tensorflow": tf.__version__,
                          "keras": keras.__version__}), flush=True)


if __name__ == "__main__":
    sys.exit(main())
