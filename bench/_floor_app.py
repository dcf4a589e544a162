"""The least a job-submitting web service can do, for bench/_submit_floor.py: a FastAPI app on
uvicorn, as the lab serves it, whose POST validates a one-field JSON body and sends the bare no-op
task (bench/_bare_celery.py). No authentication, no database, no audit row.
"""

import os

from fastapi import FastAPI
from pydantic import BaseModel

from bench._bare_celery import make_app

sender = make_app(os.environ["BARE_BROKER_URL"])
app = FastAPI()


class Submission(BaseModel):
    key: str


@app.post("/thread")
def in_a_thread(body: Submission) -> dict:
    """A sync endpoint: FastAPI runs it in its thread pool, as the lab's POST /jobs."""
    sender.send_task("bare.noop", args=[body.key], queue="bare")
    return {"key": body.key}


@app.post("/loop")
async def on_the_loop(body: Submission) -> dict:
    """An async endpoint: the send on the event loop itself, no thread hop."""
    sender.send_task("bare.noop", args=[body.key], queue="bare")
    return {"key": body.key}
