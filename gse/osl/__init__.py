"""OSL-DNN: benchmark data → knee/ankle impedance parameters for an open-source bionic leg.

Benchmark trials read from a Camargo-style tree (:func:`read_benchmark`), conversion
(:mod:`gse.osl.conversion`), the two networks, scikit-learn-style training, evaluation
against the benchmark, export, a streaming predictor for real-time use, and a simulated bypass test.
"""

# Exports load on first use (PEP 562): `import gse.osl.conversion` from the web process then costs
# neither torch nor pinocchio, which only the networks, training and the bypass leg need.
_EXPORTS = {
    "BypassResult": "gse.osl.bypass",
    "Cancelled": "gse.osl.training",
    "EquilibriumModel": "gse.osl.training",
    "EquilibriumNet": "gse.osl.networks",
    "Evaluation": "gse.osl.evaluation",
    "ImpedanceCommand": "gse.osl.streaming",
    "ImpedanceModel": "gse.osl.training",
    "ImpedanceNet": "gse.osl.networks",
    "Normalization": "gse.osl.conversion",
    "OSLLeg": "gse.osl.bypass",
    "OSLSignals": "gse.osl.conversion",
    "PAPER_PEARSON": "gse.osl.evaluation",
    "StreamingPredictor": "gse.osl.streaming",
    "TrialPrediction": "gse.osl.training",
    "bypass": "gse.osl.bypass",
    "evaluate": "gse.osl.evaluation",
    "export": "gse.osl.export",
    "export_onnx": "gse.osl.export",
    "export_torchscript": "gse.osl.export",
    "load_model": "gse.osl.training",
    "osl_signals": "gse.osl.conversion",
    "pearson": "gse.osl.evaluation",
    "read_benchmark": "gse.osl.benchmark",
}


def __getattr__(name: str):
    mod = _EXPORTS.get(name)
    if mod is None:
        raise AttributeError(f"module 'gse.osl' has no attribute {name!r}")
    import importlib

    value = getattr(importlib.import_module(mod), name)
    globals()[name] = value
    return value


__all__ = [
    "BypassResult", "Cancelled", "EquilibriumModel", "EquilibriumNet", "Evaluation", "ImpedanceCommand",
    "ImpedanceModel", "ImpedanceNet", "Normalization", "OSLLeg", "OSLSignals", "PAPER_PEARSON",
    "StreamingPredictor", "TrialPrediction", "bypass", "evaluate", "export", "export_onnx", "export_torchscript",
    "load_model", "osl_signals", "pearson", "read_benchmark",
]
