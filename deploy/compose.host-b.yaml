# Multi-host with compose, host B (e.g. a GPU box): only the router and the workers run here, and
# the router dials host A's router (published there with ROUTER_PUBLISH=0.0.0.0:7447).
#
#   scp -r host-a:geonav/deploy/secrets deploy/     # the same logins as host A (keep the dir 0700)
#   export ROUTER_A=host-a.example.org:7447
#   docker compose -f deploy/compose.yaml -f deploy/compose.host-b.yaml --env-file deploy/secrets/compose.env \
#       up -d router perception-worker --scale perception-worker=4
#
# Router B loads the same ACL and logs in to router A as `router`, over mutual TLS with the router
# certificate (host A: `geonav secrets --router-name host-a.example.org`, so that router B can verify
# the name it dials); the workers log in to router B.
# (compose reads the whole base file, hence the tokens although no HTTP service runs here.)
services:
  router:
    environment:
      # mutual TLS to host A: router A's certificate must name this host (geonav secrets --router-name)
      GEONAV_ROUTER_CONNECT: '["tls/${ROUTER_A:?set ROUTER_A to host A router address, host:port}"]'
      GEONAV_ZENOH_USER: router  # router B's login at router A
      GEONAV_ZENOH_PASSWORD: ${ZENOH_PASSWORD_ROUTER:?run geonav secrets and pass --env-file deploy/secrets/compose.env}
