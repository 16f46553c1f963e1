"""Run tokens: which messages speak for an episode's current run (issue 19, "messages carry their origin").

The orchestrator issues one per run of an episode (:func:`issue`) and hands it to the simulator and
memory when it opens the episode there. Observations, detection jobs and batches, memory's acks and
every step call carry it (``Envelope.run_token``, ``StepCall.run_token``); a receiver compares it with
the episode's (:func:`refusal`) and drops what does not match. The bus ACL decides *who* may publish
a kind of message; the token decides *for which run*: a login that may publish detections, or a
publisher left over from an earlier run of the same episode id, cannot place a batch in this run
without having seen the run's own traffic.

An episode opened without a token (a tool or test talking to one service) checks nothing.
"""

from __future__ import annotations

import hmac
import secrets
from typing import Literal

#: Random bytes per token: 256 bits, URL-safe base64 (43 characters, within ``RunToken``'s bounds).
TOKEN_BYTES = 32

Refusal = Literal["no_token", "wrong_token"]


def issue() -> str:
    """A fresh, unguessable run token."""
    return secrets.token_urlsafe(TOKEN_BYTES)


def refusal(expected: str | None, given: str | None) -> Refusal | None:
    """Why a message carrying ``given`` does not speak for a run whose token is ``expected``, or None.

    The comparison takes the same time wherever the strings differ (``hmac.compare_digest``), so a
    forger learns nothing from how fast a wrong token is refused.
    """
    if expected is None:
        return None
    if not given:
        return "no_token"
    if not hmac.compare_digest(expected.encode(), given.encode()):
        return "wrong_token"
    return None
