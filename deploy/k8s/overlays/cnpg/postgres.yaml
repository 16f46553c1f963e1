# The orchestrator replicas' shared database: a CloudNativePG cluster of three instances (one
# primary, two streaming replicas; the operator fails over to a replica if the primary's node goes
# and keeps the -rw Service on the primary). Needs the operator installed (kustomization.yaml).
# The orchestrator's connection drops at a fail-over; its next call reconnects to the new primary,
# and in between /health is 503 and submissions are refused (docs/reliability.md).
apiVersion: postgresql.cnpg.io/v1
kind: Cluster
metadata:
  name: geonav-postgres
  namespace: geonav
  labels: {app.kubernetes.io/name: postgres, app.kubernetes.io/part-of: geonav}
spec:
  instances: 3
  imageName: ghcr.io/cloudnative-pg/postgresql:17.5  # pinned: a PostgreSQL major upgrade is a decision
  primaryUpdateStrategy: unsupervised
  enablePDB: true  # the operator's own budgets: a drain never takes the primary and a replica together
  bootstrap:
    initdb: {database: geonav, owner: geonav}  # the Secret geonav-postgres-app belongs to this owner
  storage:
    size: 5Gi  # episodes, events and results; about 1 KB per step
  resources:
    requests: {cpu: 250m, memory: 512Mi}
    limits: {cpu: "1", memory: 1Gi}
