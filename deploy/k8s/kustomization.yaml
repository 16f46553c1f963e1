# GeoNav on Kubernetes with GPU perception workers and the reasoner's model served by vLLM
# (vllm/). Clusters without GPUs: overlays/cpu (offline reasoner, no vLLM).
#
#   kubectl create namespace geonav
#   kubectl -n geonav create secret generic geonav-secrets --from-literal=api-token="$(openssl rand -hex 32)"
#   kubectl apply -k deploy/k8s                 # or: kubectl apply -k deploy/k8s/overlays/cpu
#
# secret.example.yaml is deliberately not a resource: no secret ships with the manifests.
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
resources:
  - base
  - vllm
patches:
  # The reasoner's llm backend answers from vLLM (env index 3 is GEONAV_REASONER_BACKEND in base).
  - target: {group: apps, version: v1, kind: Deployment, name: reasoner}
    patch: |-
      - op: replace
        path: /spec/template/spec/containers/0/env/3
        value: {name: GEONAV_REASONER_BACKEND, value: llm}
      - op: add
        path: /spec/template/spec/containers/0/env/-
        value: {name: GEONAV_REASONER_LLM_BASE_URL, value: "http://vllm:8000/v1"}
      - op: add
        path: /spec/template/spec/containers/0/env/-
        value: {name: GEONAV_REASONER_LLM_MODEL, value: geonav-reasoner}
