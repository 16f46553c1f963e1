"""Every Zenoh key expression of the stack (ARCHITECTURE §5); no f-string keys elsewhere.

Layout: ``geonav/<service>/<stream>/<scope...>/<schema>/v<version>`` — the schema name and version
end the key (rmw_zenoh's ``<type>/<hash>``), so subscribers can wildcard the scope and a schema
bump never crosses versions. Liveliness tokens live under ``geonav/@live/<service>/<id>``.
"""

from __future__ import annotations

import re

from shared.schemas.base import Message
from shared.schemas.detection import DetectionBatch
from shared.schemas.memory import AppliedAck
from shared.schemas.observation import ObservationHeader

PREFIX = "geonav"
LIVE = f"{PREFIX}/@live"
_CHUNK = re.compile(r"^[A-Za-z0-9_.:\-]+$")


def chunk(value: str) -> str:
    """Validate one key chunk (an episode or worker id): no separators or wildcards."""
    if not _CHUNK.fullmatch(value):
        raise ValueError(f"not a valid key chunk: {value!r}")
    return value


def _v(version: int) -> str:
    return f"v{version}"


def _tail(model: type[Message]) -> str:
    """``<schema>/v<version>``: how every key ends."""
    return f"{model.schema_name}/{_v(model.schema_version)}"


# --- observations (simulator → perception) -------------------------------------------------


def observation(episode_id: str) -> str:
    return f"{PREFIX}/sim/obs/{chunk(episode_id)}/{_tail(ObservationHeader)}"


def observations_all() -> str:
    return f"{PREFIX}/sim/obs/*/{_tail(ObservationHeader)}"


def frame(episode_id: str, seq: int) -> str:
    """Queryable of the simulator: the frame bytes of the observation it published with envelope
    ``seq``. An observation whose frame section is empty is sent *by reference*: the worker the
    dispatcher assigned fetches the frame here itself, so the frame crosses the router once (the
    dispatcher relays only the header). The query's payload is the episode's run token."""
    if seq < 0:
        raise ValueError(f"not a frame sequence number: {seq}")
    return f"{PREFIX}/sim/frame/{chunk(episode_id)}/{seq}/{_v(1)}"


def frames_all() -> str:
    return f"{PREFIX}/sim/frame/*/*/{_v(1)}"


def parse_frame(key: str) -> tuple[str, int]:
    """``geonav/sim/frame/<episode>/<seq>/v1`` → (episode, seq)."""
    parts = key.split("/")
    if len(parts) != 6 or parts[:3] != [PREFIX, "sim", "frame"] or not parts[4].isdigit():
        raise ValueError(f"not a frame key: {key!r}")
    return chunk(parts[3]), int(parts[4])


def sim_step_rpc() -> str:
    """Queryable: apply one action (``{"episode_id", "action"}``) → StepResult."""
    return f"{PREFIX}/sim/rpc/step/{_v(1)}"


def sim_republish_rpc() -> str:
    """Queryable: publish the current observation of an episode again (lost-frame recovery)."""
    return f"{PREFIX}/sim/rpc/republish/{_v(1)}"


# --- perception (dispatcher ↔ workers → memory) ----------------------------------------------


def worker_job(worker_id: str) -> str:
    """Queryable of one worker: an observation payload in, a DetectionBatch out."""
    return f"{PREFIX}/perception/worker/{chunk(worker_id)}/job/{_v(1)}"


def detections(episode_id: str) -> str:
    return f"{PREFIX}/perception/det/{chunk(episode_id)}/{_tail(DetectionBatch)}"


def detections_all() -> str:
    return f"{PREFIX}/perception/det/*/{_tail(DetectionBatch)}"


# --- memory -------------------------------------------------------------------------------


def applied(episode_id: str) -> str:
    return f"{PREFIX}/memory/applied/{chunk(episode_id)}/{_tail(AppliedAck)}"


def applied_all() -> str:
    return f"{PREFIX}/memory/applied/*/{_tail(AppliedAck)}"


# --- liveliness ---------------------------------------------------------------------------


def liveliness(service: str, instance_id: str) -> str:
    return f"{LIVE}/{chunk(service)}/{chunk(instance_id)}"


def liveliness_of(service: str) -> str:
    return f"{LIVE}/{chunk(service)}/*"


def liveliness_all() -> str:
    return f"{LIVE}/*/*"


def parse_liveliness(key: str) -> tuple[str, str]:
    """``geonav/@live/<service>/<id>`` → (service, id)."""
    parts = key.split("/")
    if len(parts) != 4 or f"{parts[0]}/{parts[1]}" != LIVE:
        raise ValueError(f"not a liveliness key: {key!r}")
    return parts[2], parts[3]


def episode_of(key: str) -> str:
    """The episode chunk of an observation/detections/applied key."""
    parts = key.split("/")
    if len(parts) < 6 or parts[0] != PREFIX:
        raise ValueError(f"not an episode key: {key!r}")
    return parts[3]
