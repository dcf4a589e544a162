"""PTSR controllers of the GSE paper: adaptive RBF neural-network control (eqs. 7–22) and the
direct-position-control baseline (the same law with network, observer and τ_HDP off).

    from gse.control import AdaptiveNNController, PositionController
    ann = AdaptiveNNController(observer_gain_per_s=5.0)
"""

from gse.control._controllers import (ANN_PARTS, CONTROLLER_CHOICES, AdaptiveNNController, PositionController,
                                      ann_parts_tuple, controller_from_name)

__all__ = ["ANN_PARTS", "CONTROLLER_CHOICES", "AdaptiveNNController", "PositionController", "ann_parts_tuple",
           "controller_from_name"]
