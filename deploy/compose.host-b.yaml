# Multi-host with compose, host B (e.g. a GPU box): only the router and the workers run here, and
# the router dials host A's router (published there with ROUTER_PUBLISH=0.0.0.0:7447).
#
#   export GEONAV_API_TOKEN=unused-on-host-b GEONAV_STACK_TOKEN=unused-on-host-b ROUTER_A=host-a.example.org:7447
#   docker compose -f deploy/compose.yaml -f deploy/compose.host-b.yaml up -d router perception-worker \
#       --scale perception-worker=4
#
# (compose reads the whole base file, hence the two tokens although no HTTP service runs here.)
services:
  router:
    environment:
      GEONAV_ROUTER_CONNECT: '["tcp/${ROUTER_A:?set ROUTER_A to host A router address, host:port}"]'
