# The CPU variant with its PostgreSQL run in the cluster by the CloudNativePG operator, instead of
# an external database's DSN in geonav-secrets (the base's orchestrator-database-url).
#
#   kubectl apply --server-side -f \
#     https://raw.githubusercontent.com/cloudnative-pg/cloudnative-pg/release-1.27/releases/cnpg-1.27.0.yaml
#   kubectl apply -k deploy/k8s/overlays/cnpg
#
# The operator makes the Secret geonav-postgres-app (user geonav, its generated password, and `uri`,
# postgresql://geonav:...@geonav-postgres-rw.geonav:5432/geonav: always the current primary); every
# orchestrator, memory and simulator replica reads its DSN from there. With the GPU variant, list ../.. instead of ../cpu.
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
resources:
  - ../cpu
  - postgres.yaml
patches:
  # env index 7 of the orchestrator is GEONAV_ORCHESTRATOR_DATABASE_URL in base
  - target: {group: apps, version: v1, kind: StatefulSet, name: orchestrator}
    patch: |-
      - op: replace
        path: /spec/template/spec/containers/0/env/7
        value:
          name: GEONAV_ORCHESTRATOR_DATABASE_URL
          valueFrom:
            secretKeyRef: {name: geonav-postgres-app, key: uri, optional: false}
  # env index 7 of memory is GEONAV_MEMORY_DATABASE_URL in base (its tables are memory_*)
  - target: {group: apps, version: v1, kind: StatefulSet, name: memory}
    patch: |-
      - op: replace
        path: /spec/template/spec/containers/0/env/7
        value:
          name: GEONAV_MEMORY_DATABASE_URL
          valueFrom:
            secretKeyRef: {name: geonav-postgres-app, key: uri, optional: false}
  # env index 7 of the simulator is GEONAV_SIMULATOR_DATABASE_URL in base (its tables are sim_*)
  - target: {group: apps, version: v1, kind: StatefulSet, name: simulator}
    patch: |-
      - op: replace
        path: /spec/template/spec/containers/0/env/7
        value:
          name: GEONAV_SIMULATOR_DATABASE_URL
          valueFrom:
            secretKeyRef: {name: geonav-postgres-app, key: uri, optional: false}
