# EXAMPLE ONLY — not listed in kustomization.yaml, so `kubectl apply -k` never ships a secret.
# Create the real one yourself, e.g.:
#
#   kubectl -n geonav create secret generic geonav-secrets \
#     --from-literal=api-token="$(openssl rand -hex 32)" \
#     --from-literal=stack-token="$(openssl rand -hex 32)" \
#     --from-literal=llm-api-key="$OPENAI_API_KEY"          # only with the LLM reasoner backend
#
# api-token   -> GEONAV_API_TOKEN on the orchestrator (required: it refuses a non-loopback bind
#                without one; clients send `Authorization: Bearer <token>`).
# stack-token -> GEONAV_STACK_TOKEN on simulator, perception, memory, reasoner and orchestrator: the
#                bearer of the internal HTTP APIs (required: they refuse a non-loopback bind without it).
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
  # llm-api-key: REPLACE-ME
