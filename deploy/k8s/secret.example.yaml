# EXAMPLE ONLY — not listed in kustomization.yaml, so `kubectl apply -k` never ships a secret.
# Create the real one yourself, e.g. from what `geonav secrets` generates:
#
#   geonav secrets --out /tmp/geonav-secrets && . /tmp/geonav-secrets/compose.env
#   kubectl -n geonav create secret generic geonav-secrets \
#     --from-literal=api-token="$GEONAV_API_TOKEN" \
#     --from-literal=stack-token="$GEONAV_STACK_TOKEN" \
#     --from-file=zenoh-users=/tmp/geonav-secrets/zenoh-users.txt \
#     --from-literal=zenoh-simulator="$ZENOH_PASSWORD_SIMULATOR" \
#     --from-literal=zenoh-perception="$ZENOH_PASSWORD_PERCEPTION" \
#     --from-literal=zenoh-memory="$ZENOH_PASSWORD_MEMORY" \
#     --from-literal=zenoh-reasoner="$ZENOH_PASSWORD_REASONER" \
#     --from-literal=zenoh-orchestrator="$ZENOH_PASSWORD_ORCHESTRATOR" \
#     --from-literal=orchestrator-database-url="postgresql://geonav:PASSWORD@db.example.org:5432/geonav" \
#     --from-literal=memory-database-url="postgresql://geonav:PASSWORD@db.example.org:5432/geonav" \
#     --from-literal=llm-api-key="$OPENAI_API_KEY"          # only with the LLM reasoner backend
#
# api-token   -> GEONAV_API_TOKEN on the orchestrator (required: it refuses a non-loopback bind
#                without one; clients send `Authorization: Bearer <token>`).
# stack-token -> GEONAV_STACK_TOKEN on simulator, perception, memory, reasoner and orchestrator: the
#                bearer of the internal HTTP APIs (required: they refuse a non-loopback bind without it).
# orchestrator-database-url -> GEONAV_ORCHESTRATOR_DATABASE_URL of every orchestrator replica: the
#                PostgreSQL database they share (required; libpq URI, e.g. ?sslmode=verify-full).
#                overlays/cnpg takes the DSN from the CloudNativePG cluster's own Secret instead.
# memory-database-url -> GEONAV_MEMORY_DATABASE_URL of every memory replica and
#                GEONAV_SIMULATOR_DATABASE_URL of every simulator replica: the database holding
#                their logs and episode leases (required; the orchestrator's will do, their tables
#                are memory_* and sim_*); overlays/cnpg likewise.
# zenoh-users -> the router's usrpwd dictionary (one `user:password` per line, mounted as a file).
# zenoh-<role> -> GEONAV_ZENOH_PASSWORD of that role's pods (GEONAV_ZENOH_USER=<role>); the router
#                refuses sessions without a login and runs the per-role ACL (router-acl.json5).
# The workers' logins (one per StatefulSet ordinal) and every pod's TLS key and certificate are two
# more Secrets, made from the directories `geonav secrets` writes:
#   kubectl -n geonav create secret generic geonav-tls --from-file=/tmp/geonav-secrets/tls
#   kubectl -n geonav create secret generic geonav-worker-logins --from-file=/tmp/geonav-secrets/worker-logins
# llm-api-key -> GEONAV_REASONER_LLM_API_KEY on the reasoner (optional; leave the key out rather
#                than setting it empty).
apiVersion: v1
kind: Secret
metadata:
  name: geonav-secrets
  namespace: geonav
type: Opaque
stringData:
  api-token: REPLACE-ME-with-openssl-rand-hex-32
  stack-token: REPLACE-ME-with-another-openssl-rand-hex-32
  zenoh-users: REPLACE-ME-with-zenoh-users.txt-from-geonav-secrets
  zenoh-simulator: REPLACE-ME
  zenoh-perception: REPLACE-ME
  zenoh-memory: REPLACE-ME
  zenoh-reasoner: REPLACE-ME
  zenoh-orchestrator: REPLACE-ME
  orchestrator-database-url: REPLACE-ME-with-postgresql://user:password@host:5432/geonav
  memory-database-url: REPLACE-ME-with-postgresql://user:password@host:5432/geonav
  # llm-api-key: REPLACE-ME
