# Worlds, episodes and rendering; publishes each step's frame on Zenoh. Two replicas sharing one
# PostgreSQL log of each episode's create body and actions (services/simulator/durable.py).
#
# Each episode is served by the replica holding its lease in the database (taken at its create or
# first use, renewed every third of GEONAV_SIMULATOR_LEASE_S, every logged action fenced by it). Over
# the Zenoh step RPC only the owner answers; an HTTP request for an episode reaching another replica
# through the Service is forwarded to the owner at its advertised URL (its pod's name in the headless
# Service simulator-pods, services/simulator/forward.py). When an owner dies its lease lapses and
# the next replica asked re-creates the episode from the log and replays its actions. A StatefulSet
# for the same reasons as memory's: the pod name is the owner name (stable across restarts, never
# two pods of one name) and the pod DNS name is the address. The DSN is memory's, the Secret
# geonav-secrets' memory-database-url (the simulator's tables are sim_*), or the CloudNativePG
# cluster of overlays/cnpg. Each replica keeps its world on a claim of its own (data-simulator-N):
# generated on its first start, the same world in each (one seed).
apiVersion: apps/v1
kind: StatefulSet
metadata:
  name: simulator
  namespace: geonav
  labels: {app.kubernetes.io/name: simulator, app.kubernetes.io/component: simulation, app.kubernetes.io/part-of: geonav}
spec:
  replicas: 2
  serviceName: simulator-pods
  podManagementPolicy: Parallel  # replicas are peers
  updateStrategy: {type: RollingUpdate}
  selector:
    matchLabels: {app.kubernetes.io/name: simulator}
  template:
    metadata:
      labels: {app.kubernetes.io/name: simulator, app.kubernetes.io/component: simulation, app.kubernetes.io/part-of: geonav}
      annotations: {prometheus.io/scrape: "true", prometheus.io/port: "8101", prometheus.io/path: /metrics}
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
            matchLabels: {app.kubernetes.io/name: simulator}
      containers:
        - name: simulator
          image: geonav:0.1.0
          imagePullPolicy: IfNotPresent
          command: ["geonav", "serve", "simulator"]
          env:
            - {name: GEONAV_ZENOH_ENDPOINT, value: tls/router:7447}  # mutual TLS (docs/reliability.md, "Trust model")
            - {name: GEONAV_ZENOH_TLS_ROOT_CA, value: /etc/geonav/tls/ca.pem}
            - {name: GEONAV_ZENOH_TLS_CERTIFICATE, value: /etc/geonav/tls/tls.crt}
            - {name: GEONAV_ZENOH_TLS_PRIVATE_KEY, value: /etc/geonav/tls/tls.key}
            - name: GEONAV_STACK_TOKEN  # the internal APIs' bearer (docs/reliability.md, "Trust model")
              valueFrom:
                secretKeyRef: {name: geonav-secrets, key: stack-token, optional: false}
            - {name: GEONAV_SIMULATOR_HOST, value: 0.0.0.0}
            - {name: GEONAV_SIMULATOR_DATA_DIR, value: /var/lib/geonav/data}
            - name: GEONAV_SIMULATOR_DATABASE_URL  # postgresql://user:password@host:5432/db
              valueFrom:
                secretKeyRef: {name: geonav-secrets, key: memory-database-url, optional: false}
            - name: GEONAV_SIMULATOR_OWNER_ID  # the pod name: stable across restarts, distinct per replica
              valueFrom: {fieldRef: {fieldPath: metadata.name}}
            - {name: GEONAV_SIMULATOR_LEASE_S, value: "15"}  # a dead replica's episodes move after this long
            # where the other replicas forward the HTTP asks for this replica's episodes
            - name: GEONAV_SIMULATOR_ADVERTISE_URL
              value: "http://$(GEONAV_SIMULATOR_OWNER_ID).simulator-pods.geonav.svc:8101"
            - {name: GEONAV_ZENOH_USER, value: simulator}  # its bus login (docs/reliability.md, "Trust model")
            - name: GEONAV_ZENOH_PASSWORD
              valueFrom:
                secretKeyRef: {name: geonav-secrets, key: zenoh-simulator, optional: false}
          ports:
            - {name: http, containerPort: 8101, protocol: TCP}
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
              - {key: simulator.pem, path: tls.crt}
              - {key: simulator.key, path: tls.key}
            defaultMode: 0440  # root:fsGroup (10001): this pod's user reads it, no one else
        - name: tmp
          emptyDir: {}
  volumeClaimTemplates:  # data-simulator-0, -1: each replica's world (ReadWriteOnce, one pod each)
    - metadata:
        name: data
        labels: {app.kubernetes.io/name: simulator, app.kubernetes.io/part-of: geonav}
      spec:
        accessModes: [ReadWriteOnce]
        resources:
          requests:
            storage: 10Gi  # the world (generated on first start, or a CityNav dataset copied in)
---
apiVersion: v1
kind: Service
metadata:
  name: simulator
  namespace: geonav
  labels: {app.kubernetes.io/name: simulator, app.kubernetes.io/part-of: geonav}
spec:
  selector: {app.kubernetes.io/name: simulator}
  ports:
    - {name: http, port: 8101, targetPort: http, protocol: TCP}
---
# Each replica's own address (simulator-0.simulator-pods.geonav.svc, ...): where the others forward
# the HTTP asks for its episodes. Not-ready pods are listed too: a replica that just turned unready
# still answers for the episodes it holds until it hands them back.
apiVersion: v1
kind: Service
metadata:
  name: simulator-pods
  namespace: geonav
  labels: {app.kubernetes.io/name: simulator, app.kubernetes.io/part-of: geonav}
spec:
  clusterIP: None
  publishNotReadyAddresses: true
  selector: {app.kubernetes.io/name: simulator}
  ports:
    - {name: http, port: 8101, targetPort: http, protocol: TCP}
