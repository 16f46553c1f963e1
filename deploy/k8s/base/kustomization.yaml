# The GeoNav manifests; deploy/k8s/kustomization.yaml (GPU workers) and overlays/cpu build on it.
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
namespace: geonav
resources:
  - namespace.yaml
  - storage.yaml
  - router.yaml
  - simulator.yaml
  - perception.yaml
  - memory.yaml
  - reasoner.yaml
  - orchestrator.yaml
  - perception-worker.yaml
  - disruption.yaml
# Point these at your registry, in the kustomization you apply:
#   (cd deploy/k8s && kustomize edit set image geonav=registry.example.org/geonav:0.1.0)
images:
  - name: geonav
    newTag: 0.1.0
  - name: geonav-gpu
    newTag: 0.1.0
