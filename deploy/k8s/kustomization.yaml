# GeoNav on Kubernetes with GPU perception workers and the reasoner's model served by vLLM
# (vllm/). Clusters without GPUs: overlays/cpu (offline reasoner, no vLLM).
#
#   kubectl create namespace geonav
#   geonav secrets --out deploy/secrets --workers 16        # tokens, logins, the stack CA and certificates
#   kubectl -n geonav create secret generic geonav-secrets ...   # the keys secret.example.yaml lists
#   kubectl -n geonav create secret generic geonav-tls --from-file=deploy/secrets/tls
#   kubectl -n geonav create secret generic geonav-worker-logins --from-file=deploy/secrets/worker-logins
#   kubectl apply -k deploy/k8s                 # or: kubectl apply -k deploy/k8s/overlays/cpu
#
# The orchestrator replicas share a PostgreSQL database: an external one named by the key
# orchestrator-database-url of geonav-secrets, or one run in the cluster by CloudNativePG
# (overlays/cnpg; deploy/README.md §4.1).
#
# Every Zenoh link is mutual TLS (tls/router:7447): each pod mounts its own key and certificate
# from geonav-tls; each worker pod of the StatefulSet gets its own login from geonav-worker-logins.
# secret.example.yaml is deliberately not a resource: no secret ships with the manifests.
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
resources:
  - base
  - vllm
patches:
  # The reasoner's llm backend answers from vLLM (env index 6 is GEONAV_REASONER_BACKEND in base).
  - target: {group: apps, version: v1, kind: Deployment, name: reasoner}
    patch: |-
      - op: replace
        path: /spec/template/spec/containers/0/env/6
        value: {name: GEONAV_REASONER_BACKEND, value: llm}
      - op: add
        path: /spec/template/spec/containers/0/env/-
        value: {name: GEONAV_REASONER_LLM_BASE_URL, value: "http://vllm:8000/v1"}
      - op: add
        path: /spec/template/spec/containers/0/env/-
        value: {name: GEONAV_REASONER_LLM_MODEL, value: geonav-reasoner}
