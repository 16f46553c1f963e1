"""The throwaway PostgreSQL cluster of the tests: the bench's tool (:mod:`services.bench.pgcluster`).

It lives in ``services/bench`` because ``geonav bench scale`` starts one too, and the bench does not
import the tests.
"""

from services.bench.pgcluster import Cluster, server_bindir, throwaway_cluster, unavailable_reason

__all__ = ["Cluster", "server_bindir", "throwaway_cluster", "unavailable_reason"]
