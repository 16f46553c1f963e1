# Schematic cognitive map and hierarchical scene graph, as N replicas sharing one PostgreSQL log.
#
# Each episode is served by the replica holding its lease in the database (services/memory/ownership.py:
# taken on first use, renewed every third of GEONAV_MEMORY_LEASE_S, every write of its log fenced by the
# lease). Detections reach every replica on the bus and only the owner takes them; an HTTP request
# for an episode reaching another replica through the Service is forwarded to the owner at its
# advertised URL (its pod's name in the headless Service memory-pods). A StatefulSet for the same
# reasons as the orchestrator's: the pod name is the owner name (stable across restarts, never two
# pods of one name) and the pod DNS name is the address. The DSN is the Secret geonav-secrets'
# memory-database-url (the orchestrator's database will do: memory's tables are memory_*), or the
# CloudNativePG cluster of overlays/cnpg; no SQLite file, no volume claim.
apiVersion: apps/v1
kind: StatefulSet
metadata:
  name: memory
  namespace: geonav
  labels: {app.kubernetes.io/name: memory, app.kubernetes.io/component: memory, app.kubernetes.io/part-of: geonav}
spec:
  replicas: 2
  serviceName: memory-pods
  podManagementPolicy: Parallel  # replicas are peers
  updateStrategy: {type: RollingUpdate}
  selector:
    matchLabels: {app.kubernetes.io/name: memory}
  template:
    metadata:
      labels: {app.kubernetes.io/name: memory, app.kubernetes.io/component: memory, app.kubernetes.io/part-of: geonav}
      annotations: {prometheus.io/scrape: "true", prometheus.io/port: "8103", prometheus.io/path: /metrics}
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
            matchLabels: {app.kubernetes.io/name: memory}
      containers:
        - name: memory
          image: geonav:0.1.0
          imagePullPolicy: IfNotPresent
          command: ["geonav", "serve", "memory"]
          env:
            - {name: GEONAV_ZENOH_ENDPOINT, value: tls/router:7447}  # mutual TLS (docs/reliability.md, "Trust model")
            - {name: GEONAV_ZENOH_TLS_ROOT_CA, value: /etc/geonav/tls/ca.pem}
            - {name: GEONAV_ZENOH_TLS_CERTIFICATE, value: /etc/geonav/tls/tls.crt}
            - {name: GEONAV_ZENOH_TLS_PRIVATE_KEY, value: /etc/geonav/tls/tls.key}
            - name: GEONAV_STACK_TOKEN  # the internal APIs' bearer (docs/reliability.md, "Trust model")
              valueFrom:
                secretKeyRef: {name: geonav-secrets, key: stack-token, optional: false}
            - {name: GEONAV_MEMORY_HOST, value: 0.0.0.0}
            - {name: GEONAV_MEMORY_DATA_DIR, value: /var/lib/geonav/data}
            - name: GEONAV_MEMORY_DATABASE_URL  # postgresql://user:password@host:5432/db
              valueFrom:
                secretKeyRef: {name: geonav-secrets, key: memory-database-url, optional: false}
            - name: GEONAV_MEMORY_OWNER_ID  # the pod name: stable across restarts, distinct per replica
              valueFrom: {fieldRef: {fieldPath: metadata.name}}
            - {name: GEONAV_MEMORY_LEASE_S, value: "15"}  # a dead replica's episodes move after this long
            # where the other replicas forward the HTTP asks for this replica's episodes
            - {name: GEONAV_MEMORY_ADVERTISE_URL, value: "http://$(GEONAV_MEMORY_OWNER_ID).memory-pods.geonav.svc:8103"}
            - {name: GEONAV_ZENOH_USER, value: memory}  # its bus login (docs/reliability.md, "Trust model")
            - name: GEONAV_ZENOH_PASSWORD
              valueFrom:
                secretKeyRef: {name: geonav-secrets, key: zenoh-memory, optional: false}
          ports:
            - {name: http, containerPort: 8103, protocol: TCP}
          # /live answers once the app is up; start-up (router connection, world generation, models)
          # may take minutes, hence the startup probe's budget of 60 x 5 s.
          startupProbe:
            httpGet: {path: /live, port: http}
            periodSeconds: 5
            failureThreshold: 60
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
            requests: {cpu: 500m, memory: 1Gi}
            limits: {cpu: "2", memory: 4Gi}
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
              - {key: memory.pem, path: tls.crt}
              - {key: memory.key, path: tls.key}
            defaultMode: 0440  # root:fsGroup (10001): this pod's user reads it, no one else
        - name: data
          emptyDir: {}
        - name: tmp
          emptyDir: {}
---
apiVersion: v1
kind: Service
metadata:
  name: memory
  namespace: geonav
  labels: {app.kubernetes.io/name: memory, app.kubernetes.io/part-of: geonav}
spec:
  selector: {app.kubernetes.io/name: memory}
  ports:
    - {name: http, port: 8103, targetPort: http, protocol: TCP}
---
# Each replica's own address (memory-0.memory-pods.geonav.svc, ...): where the others forward the
# HTTP asks for its episodes. Not-ready pods are listed too: a replica that just turned unready still
# answers for the episodes it holds until it hands them back.
apiVersion: v1
kind: Service
metadata:
  name: memory-pods
  namespace: geonav
  labels: {app.kubernetes.io/name: memory, app.kubernetes.io/part-of: geonav}
spec:
  clusterIP: None
  publishNotReadyAddresses: true
  selector: {app.kubernetes.io/name: memory}
  ports:
    - {name: http, port: 8103, targetPort: http, protocol: TCP}
