# The public REST API (/v1) and the episode runner, as N replicas sharing one PostgreSQL database.
#
# Any replica answers any request (reads and SSE of another replica's run come through the store);
# each episode is run by one replica at a time under a lease in the database (claimed with
# FOR UPDATE SKIP LOCKED, renewed every third of GEONAV_ORCHESTRATOR_LEASE_S, finish fenced by
# owner). A StatefulSet, not a Deployment: the pod name (orchestrator-0, orchestrator-1, ...) is the
# replica's owner name (GEONAV_ORCHESTRATOR_OWNER_ID, downward API) and survives a restart, so a
# restarted pod renews its own leases first and gets its runs back at once; a Deployment's new pod
# would have a new name, and its predecessor's runs would wait out the lease for another replica.
# The StatefulSet also never runs two pods of one name at once (unless a pod is force-deleted:
# deploy/README.md), which the owner-fenced leases rely on.
# The database's DSN is the Secret geonav-secrets' orchestrator-database-url (an external
# PostgreSQL), or the CloudNativePG cluster of overlays/cnpg; no SQLite file, no volume claim.
apiVersion: apps/v1
kind: StatefulSet
metadata:
  name: orchestrator
  namespace: geonav
  labels: {app.kubernetes.io/name: orchestrator, app.kubernetes.io/component: api, app.kubernetes.io/part-of: geonav}
spec:
  replicas: 2
  podManagementPolicy: Parallel  # replicas are peers: no reason to start them one by one
  updateStrategy: {type: RollingUpdate}
  selector:
    matchLabels: {app.kubernetes.io/name: orchestrator}
  template:
    metadata:
      labels: {app.kubernetes.io/name: orchestrator, app.kubernetes.io/component: api, app.kubernetes.io/part-of: geonav}
      annotations: {prometheus.io/scrape: "true", prometheus.io/port: "8105", prometheus.io/path: /metrics}
    spec:
      enableServiceLinks: false  # no <SERVICE>_PORT variables that could collide with GEONAV_* settings
      automountServiceAccountToken: false
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
        seccompProfile: {type: RuntimeDefault}
      terminationGracePeriodSeconds: 30
      # one replica per node where the cluster has the nodes: losing a node loses one replica
      topologySpreadConstraints:
        - maxSkew: 1
          topologyKey: kubernetes.io/hostname
          whenUnsatisfiable: ScheduleAnyway
          labelSelector:
            matchLabels: {app.kubernetes.io/name: orchestrator}
      containers:
        - name: orchestrator
          image: geonav:0.1.0
          imagePullPolicy: IfNotPresent
          command: ["geonav", "serve", "orchestrator"]
          env:
            - {name: GEONAV_ZENOH_ENDPOINT, value: tls/router:7447}  # mutual TLS (docs/reliability.md, "Trust model")
            - {name: GEONAV_ZENOH_TLS_ROOT_CA, value: /etc/geonav/tls/ca.pem}
            - {name: GEONAV_ZENOH_TLS_CERTIFICATE, value: /etc/geonav/tls/tls.crt}
            - {name: GEONAV_ZENOH_TLS_PRIVATE_KEY, value: /etc/geonav/tls/tls.key}
            - name: GEONAV_STACK_TOKEN  # the internal APIs' bearer (docs/reliability.md, "Trust model")
              valueFrom:
                secretKeyRef: {name: geonav-secrets, key: stack-token, optional: false}
            - {name: GEONAV_ORCHESTRATOR_HOST, value: 0.0.0.0}
            - {name: GEONAV_ORCHESTRATOR_DATA_DIR, value: /var/lib/geonav/data}
            - name: GEONAV_ORCHESTRATOR_DATABASE_URL  # postgresql://user:password@host:5432/db
              valueFrom:
                secretKeyRef: {name: geonav-secrets, key: orchestrator-database-url, optional: false}
            - name: GEONAV_ORCHESTRATOR_OWNER_ID  # the pod name: stable across restarts, distinct per replica
              valueFrom: {fieldRef: {fieldPath: metadata.name}}
            - {name: GEONAV_ORCHESTRATOR_LEASE_S, value: "15"}  # a dead replica's runs move after this long
            - {name: GEONAV_ORCHESTRATOR_SIMULATOR_URL, value: http://simulator:8101}
            - {name: GEONAV_ORCHESTRATOR_PERCEPTION_URL, value: http://perception:8102}
            - {name: GEONAV_ORCHESTRATOR_MEMORY_URL, value: http://memory:8103}
            - {name: GEONAV_ORCHESTRATOR_REASONER_URL, value: http://reasoner:8104}
            - name: GEONAV_API_TOKEN
              valueFrom:
                secretKeyRef: {name: geonav-secrets, key: api-token, optional: false}
            - {name: GEONAV_ZENOH_USER, value: orchestrator}  # its bus login (docs/reliability.md, "Trust model")
            - name: GEONAV_ZENOH_PASSWORD
              valueFrom:
                secretKeyRef: {name: geonav-secrets, key: zenoh-orchestrator, optional: false}
          ports:
            - {name: http, containerPort: 8105, protocol: TCP}
          # /live answers once the app is up; start-up (router connection, world generation, models)
          # may take minutes, hence the startup probe's budget of 60 x 5 s.
          startupProbe:
            httpGet: {path: /live, port: http}
            periodSeconds: 5
            failureThreshold: 60
          # 503 while the bus or the episode database is unreachable (the reason in the body): the
          # Service stops sending a replica requests it could not persist
          readinessProbe:
            httpGet: {path: /health, port: http}
            periodSeconds: 5
            timeoutSeconds: 3
            failureThreshold: 3
          livenessProbe:
            httpGet: {path: /live, port: http}
            periodSeconds: 10
            timeoutSeconds: 3
            failureThreshold: 3
          resources:
            requests: {cpu: 250m, memory: 512Mi}
            limits: {cpu: "1", memory: 1Gi}
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities: {drop: [ALL]}
          volumeMounts:
            - {name: data, mountPath: /var/lib/geonav/data}
            - {name: tmp, mountPath: /tmp}
            - {name: tls, mountPath: /etc/geonav/tls, readOnly: true}
      volumes:
        - name: tls  # its own key and certificate and the stack CA: no other item of the Secret
          secret:
            secretName: geonav-tls
            items:
              - {key: ca.pem, path: ca.pem}
              - {key: orchestrator.pem, path: tls.crt}
              - {key: orchestrator.key, path: tls.key}
            defaultMode: 0440  # root:fsGroup (10001): this pod's user reads it, no one else
        - name: data
          emptyDir: {}
        - name: tmp
          emptyDir: {}
---
apiVersion: v1
kind: Service
metadata:
  name: orchestrator
  namespace: geonav
  labels: {app.kubernetes.io/name: orchestrator, app.kubernetes.io/part-of: geonav}
spec:
  selector: {app.kubernetes.io/name: orchestrator}
  ports:
    - {name: http, port: 8105, targetPort: http, protocol: TCP}
