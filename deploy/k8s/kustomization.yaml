# GeoNav on Kubernetes with GPU perception workers. Clusters without GPUs: overlays/cpu.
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
