"""The trivial kind: proves the submit → worker → result path end to end, and (with
``children``) the fan-out path a study uses."""

from __future__ import annotations

import time

from workers.runner import JobContext, JobFailed, succeeded_children


def run(ctx: JobContext, p) -> dict:
    if p.children:
        return _fan_out(ctx, p)
    for i in range(p.steps):
        ctx.check_cancel()
        if p.sleep_s:
            _sleep(ctx, p.sleep_s / p.steps)
        ctx.progress((i + 1) / p.steps, f"step {i + 1} of {p.steps}")
    if p.fail:
        raise JobFailed("failed on request (fail=true)")
    ctx.log(f"echo: {p.message}")
    return {"message": p.message, "steps": p.steps}


def _sleep(ctx: JobContext, seconds: float) -> None:
    """Sleep in short slices, checking for cancel between them (a one-step hour-long sleep was
    not cancellable)."""
    end = time.monotonic() + seconds
    while (left := end - time.monotonic()) > 0:
        ctx.check_cancel()
        time.sleep(min(0.2, left))


def _fan_out(ctx: JobContext, p) -> dict:
    if ctx.phase != "collect":
        for i, child in enumerate(p.children):
            ctx.submit_child("noop", child, key=str(i))
        ctx.log(f"submitted {len(p.children)} child jobs")
        ctx.wait_for_children()
    kids = succeeded_children(ctx.job_id)
    return {"message": p.message, "children": [k["result"] for k in kids]}
