"""`simulate` for knee, knee–ankle and foot prostheses (issue 14): the robot replays the capture's
residual thigh (gse.sim._thigh); the OSL takes its two trained models from the registry."""

from __future__ import annotations




def simulate_socket_job(ctx, p, recording, entry, mass, progress):
    from gse.sim._thigh import simulate_socket

    eq = imp = None
    if p.model_equilibrium is not None:
        from workers.kinds.osl import _load

        eq, _ = _load(ctx, p.model_equilibrium, "equilibrium")
        imp, _ = _load(ctx, p.model_impedance, "impedance")
        eq.model_id, imp.model_id = p.model_equilibrium, p.model_impedance
        ctx.log(f"OSL driven by models {p.model_equilibrium} (equilibrium) and {p.model_impedance} (impedance)")
    return simulate_socket(recording, entry, p.speed_mps, p.duration_s, p.seed, mass, reference=recording,
                           progress=progress, should_stop=ctx.should_stop, rig=p.rig, controller=p.controller,
                           model_equilibrium=eq, model_impedance=imp)
