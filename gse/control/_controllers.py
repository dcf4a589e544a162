"""Controller descriptions: gains and choices, built once; the compiled law is in ``_law``.

``AdaptiveNNController`` is eqs. 7–22 of the GSE paper; ``PositionController`` (direct position
control) is the same law with κ̂ = 0, τ̂_d = 0 and τ_HDP = 0 and the same K1, K2, torque limits and
gravity handling, so a comparison isolates the network, the observer and τ_HDP.

Open choices of the paper, made here (see also ``CONTROLLER_CHOICES``):

* χ(e2) = L·M_jd(q)·e2, so R(e2) = L·M_jd and R·M_jd⁻¹ = L·I in eq. 19 (no inverse needed).
* Z = [x1, x2, ė2, α̇1]; ė2 is the previous step's filtered finite difference (the current
  torque's effect cannot be in Z); α̇1 = −K1(x2 − ẋ_d) + ẍ_d is known exactly.
* RBF centres lie on the reference's own states over one stride (the region the state visits),
  each Z component scaled by its spread over the reference; ψ_j = exp(−|Z̃ − c_j|²/(2b²)).
* Gravity: ``gravity="nominal"`` (default, the lead's decision) feeds G_jd(q) of the nominal model
  forward in both controllers and leaves the network/observer the mismatch; ``"learned"`` leaves all of G_j to
  them as eq. 14 writes it (the baseline then has no gravity term at all).
* τ_HDP = −J_sᵀ(W_lp − W_payload): the measured interface wrench, low-passed, less the static
  wrench of the nominal rigid payload already in G_jd; the observer treats τ_HDP as a measured
  part of the disturbance.
* M_jd, C_jd, G_jd: the robot with Table I masses and the hanging leg as a rigid payload on
  link 6 (locked at hip angle 0); C_jd is the Christoffel-symbol Coriolis matrix of that model (what
  pinocchio's computeCoriolisMatrix returns), applied as products in O(n).
* Anti-windup: the adaptive law is paused on a joint whose torque is saturated.
"""

from __future__ import annotations

from dataclasses import dataclass, field, asdict

import numpy as np

from gse.control import _law as law

CONTROLLER_CHOICES = {
    "chi": "χ(e2) = L·M_jd·e2 ⇒ R(e2)·M_jd⁻¹ = L·I",
    "z_inputs": "Z = [x1, x2, ė2 (previous step, first-order filtered), α̇1]",
    "rbf_centres": "reference states Z_d over one stride, evenly in time; Z scaled per component by its spread",
    "gravity": "nominal G_jd fed forward in both controllers (option 'learned': left to network/observer)",
    "tau_hdp": "−J_sᵀ(low-passed measured wrench − static wrench of the nominal rigid payload)",
    "nominal_model": "Table I robot + leg as rigid payload on link 6 (hip locked at 0); plant differs (see MISMATCH)",
    "observer": "τ_HDP treated as a measured disturbance part; the applied (saturated) torque drives eq. 19",
    "discretisation": "explicit Euler at the 1 kHz control period for ê3, κ̂ and the filters",
    "anti_windup": "adaptation (eq. 15) paused on joints whose torque is saturated",
    "nominal_products": "G_jd, C_jd·α1, C_jd·x2 and M_jd·e2 in O(n) (Christoffel C, as pinocchio's computeCoriolisMatrix)",
}


@dataclass(frozen=True)
class PositionController:
    """Direct position control: τ = −e1 − K2·e2 + C_jd·α1 (+ G_jd), saturated."""

    k1_per_s: tuple = (30.0, 30.0, 30.0, 30.0, 30.0, 30.0)
    k2_nms_per_rad: tuple = (300.0, 300.0, 150.0, 30.0, 30.0, 12.0)
    gravity: str = "nominal"
    torque_limit_nm: tuple | None = None  # None: the robot's limits
    name: str = field(default="position", init=False)

    def __post_init__(self):
        if self.gravity not in ("nominal", "learned"):
            raise ValueError(f"gravity must be 'nominal' or 'learned', got {self.gravity!r}")
        if len(self.k1_per_s) != 6 or len(self.k2_nms_per_rad) != 6:
            raise ValueError("k1_per_s and k2_nms_per_rad need 6 values")
        if min(self.k1_per_s) <= 0 or min(self.k2_nms_per_rad) <= 1.0:
            raise ValueError("K1 > 0 and K2 − I > 0 are needed (Proof 1)")

    uses_network = False
    uses_observer = False
    uses_hdp_torque = False

    def describe(self) -> dict:
        d = asdict(self)
        d["name"] = self.name
        d["choices"] = CONTROLLER_CHOICES
        return d

    def kernel_parameters(self, torque_limit_nm, payload_mass_kg: float, payload_com_m, dt_s: float,
                          inv2b2: float = 0.0) -> np.ndarray:
        cp = np.zeros(law.CP_SIZE)
        cp[law.CP_K1:law.CP_K1 + 6] = self.k1_per_s
        cp[law.CP_K2:law.CP_K2 + 6] = self.k2_nms_per_rad
        cp[law.CP_TAU_LIM:law.CP_TAU_LIM + 6] = self.torque_limit_nm or torque_limit_nm
        cp[law.CP_GRAV_NOM] = 1.0 if self.gravity == "nominal" else 0.0
        cp[law.CP_DT] = dt_s
        cp[law.CP_PAYLOAD_M] = payload_mass_kg
        cp[law.CP_PAYLOAD_C:law.CP_PAYLOAD_C + 3] = payload_com_m
        cp[law.CP_W_ALPHA] = 1.0
        cp[law.CP_E2D_ALPHA] = 1.0
        cp[law.CP_INV2B2] = inv2b2
        return cp

    def network_layout(self, reference, stride_s: tuple[float, float]):
        """No network: one dummy centre."""
        return np.zeros((1, 24)), np.ones(24), 0.0


@dataclass(frozen=True)
class AdaptiveNNController(PositionController):
    """Adaptive RBF neural-network control with a disturbance observer (eqs. 7–22)."""

    n_nodes: int = 60
    gamma: tuple = (5.0, 5.0, 2.5, 0.3, 0.3, 0.1)
    sigma: float = 2e-4
    observer_gain_per_s: float = 5.0
    rbf_width: float = 1.5               # b in units of the mean spacing of neighbouring centres
    e2dot_cutoff_hz: float = 30.0
    wrench_cutoff_hz: float = 40.0
    e2dot_scale: float = 10.0            # ė2's part of Z is scaled by this × the spread of ẍ_d
    use_network: bool = True
    use_observer: bool = True
    use_hdp_torque: bool = True
    antiwindup: bool = True              # pause adaptation on joints whose torque is saturated
    name: str = field(default="ann", init=False)

    @property
    def uses_network(self):
        return self.use_network

    @property
    def uses_observer(self):
        return self.use_observer

    @property
    def uses_hdp_torque(self):
        return self.use_hdp_torque

    @property
    def parts(self) -> list[str]:
        """The ANN parts switched on (names of ANN_PARTS)."""
        on = {"network": self.use_network, "observer": self.use_observer, "force_feedforward": self.use_hdp_torque}
        return [k for k in ("network", "observer", "force_feedforward") if on[k]]

    def describe(self) -> dict:
        d = super().describe()
        d["parts"] = self.parts
        return d

    def kernel_parameters(self, torque_limit_nm, payload_mass_kg, payload_com_m, dt_s, inv2b2=0.0):
        cp = super().kernel_parameters(torque_limit_nm, payload_mass_kg, payload_com_m, dt_s, inv2b2)
        cp[law.CP_GAMMA:law.CP_GAMMA + 6] = self.gamma
        cp[law.CP_SIGMA] = self.sigma
        cp[law.CP_L] = self.observer_gain_per_s
        cp[law.CP_USE_OBS] = float(self.use_observer)
        cp[law.CP_USE_NN] = float(self.use_network)
        cp[law.CP_USE_HDP] = float(self.use_hdp_torque)
        cp[law.CP_E2D_ALPHA] = _alpha(self.e2dot_cutoff_hz, dt_s)
        cp[law.CP_W_ALPHA] = _alpha(self.wrench_cutoff_hz, dt_s)
        cp[law.CP_ANTIWINDUP] = float(self.antiwindup)
        return cp

    def network_layout(self, reference, stride_s):
        """Centres (l, 24), Z scales (24,) and 1/(2b²) from a joint reference over one stride."""
        t = reference.time_s
        q, v, a = reference.q_rad, reference.qd_rad_s, reference.qdd_rad_s2
        sq = np.maximum(q.std(axis=0), 1e-3)
        sv = np.maximum(v.std(axis=0), 1e-2)
        sa = np.maximum(a.std(axis=0), 1e-1)
        zscale = np.concatenate([sq, sv, self.e2dot_scale * sa, sa])
        t0, t1 = stride_s
        ts = t0 + (t1 - t0) * (np.arange(self.n_nodes) + 0.5) / self.n_nodes
        idx = np.clip(np.searchsorted(t, ts), 0, len(t) - 1)
        Z = np.hstack([q[idx], v[idx], np.zeros((len(idx), 6)), a[idx]]) / zscale
        gaps = np.linalg.norm(np.diff(np.vstack([Z, Z[:1]]), axis=0), axis=1)
        b = self.rbf_width * max(float(np.mean(gaps)), 1e-6)
        return np.ascontiguousarray(Z), zscale, 1.0 / (2.0 * b * b)


def _alpha(fc_hz: float, dt: float) -> float:
    """Coefficient of a first-order low-pass at fc_hz sampled at dt."""
    if fc_hz <= 0:
        return 1.0
    rc = 1.0 / (2.0 * np.pi * fc_hz)
    return dt / (rc + dt)


ANN_PARTS = ("network", "observer", "force_feedforward")
"""The ANN's three parts: the RBF term κ̂ᵀψ(Z) (eqs. 13–15), the disturbance observer τ̂_d (eqs. 17–22)
and the force feed-forward τ_HDP (eq. 12)."""


def ann_parts_tuple(parts) -> tuple[str, ...]:
    """A subset of :data:`ANN_PARTS` in canonical order (None: all three); a clear error otherwise."""
    if parts is None:
        return ANN_PARTS
    if isinstance(parts, str):
        parts = [parts]
    parts = list(parts)
    unknown = [x for x in parts if x not in ANN_PARTS]
    if unknown:
        raise ValueError(f"unknown ANN part(s) {unknown} (use a subset of {', '.join(ANN_PARTS)})")
    if len(set(parts)) != len(parts):
        raise ValueError(f"ann_parts repeats a part: {parts}")
    return tuple(x for x in ANN_PARTS if x in parts)


def controller_from_name(name, ann_parts=None) -> PositionController:
    """'position' | 'ann' | a controller description → a controller description. ``ann_parts``
    (a subset of :data:`ANN_PARTS`, default all three) switches the ANN's parts on; with none of
    them the ANN is the position controller's law."""
    if isinstance(name, PositionController):
        if ann_parts is not None:
            raise ValueError("ann_parts applies to controller 'ann' by name, not to a given description")
        return name
    if name == "position":
        if ann_parts is not None and tuple(ann_parts) != ANN_PARTS:
            raise ValueError("ann_parts applies to the ANN controller only")
        return PositionController()
    if name == "ann":
        parts = ann_parts_tuple(ann_parts)
        return AdaptiveNNController(use_network="network" in parts, use_observer="observer" in parts,
                                    use_hdp_torque="force_feedforward" in parts)
    raise ValueError(f"unknown controller {name!r} (use 'position' or 'ann')")
