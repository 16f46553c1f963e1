# Persistent state. Each claim is ReadWriteOnce and belongs to one single-replica Deployment with
# the Recreate strategy: SQLite files are never opened by two pods at once. The orchestrator and
# memory have none: their replicas keep their state in PostgreSQL (orchestrator.yaml, memory.yaml);
# each simulator replica's world is on a claim of its StatefulSet's (simulator.yaml).
# The Grounding DINO and SAM directories (Hugging Face format), read by every GPU worker. Fill it
# once (deploy/README.md); ReadOnlyMany needs a storage class that offers it (NFS, CephFS, a
# pre-provisioned volume...). The CPU overlay removes this claim.
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: perception-models
  namespace: geonav
  labels: {app.kubernetes.io/name: perception-worker, app.kubernetes.io/part-of: geonav}
spec:
  accessModes: [ReadOnlyMany]
  resources:
    requests:
      storage: 20Gi
