# The Zenoh router every service connects to (tcp/router:7447). One replica: clients of two
# unlinked routers would not see each other; a restart is survived by every client reconnecting.
apiVersion: v1
kind: ConfigMap
metadata:
  name: zenoh-router
  namespace: geonav
  labels: {app.kubernetes.io/name: router, app.kubernetes.io/part-of: geonav}
data:
  # Same content as deploy/zenoh/router.json5 (a contract test keeps them equal).
  router.json5: |
    // GeoNav Zenoh router: the base configuration on one host, in compose and in Kubernetes.
    //
    // `geonav serve router` loads this file (GEONAV_ROUTER_CONFIG_FILE) first and then writes its own
    // settings over it (shared/bus.py::build_config):
    //   mode                           "router"
    //   listen/endpoints               GEONAV_ROUTER_LISTEN   (a JSON list; default ["tcp/127.0.0.1:7447"])
    //   connect/endpoints              GEONAV_ROUTER_CONNECT  (only when set; otherwise this file's list stays)
    //   scouting/multicast/enabled     false
    //   scouting/delay                 0
    //   transport/link/tx/lease        GEONAV_ROUTER_LEASE_MS (default 2000)
    //   transport/shared_memory/enabled  GEONAV_ZENOH_SHARED_MEMORY (default true)
    // Endpoints therefore never go in this file: listen/endpoints written here would be overwritten.
    {
      mode: "router",
      scouting: {
        multicast: { enabled: false },
        // Services connect to their router by address; gossip would only make routers try addresses
        // they hear about (container-internal ones are unreachable from other hosts).
        gossip: { enabled: false },
      },
    }
---
apiVersion: apps/v1
kind: Deployment
metadata:
  name: router
  namespace: geonav
  labels: {app.kubernetes.io/name: router, app.kubernetes.io/component: bus, app.kubernetes.io/part-of: geonav}
spec:
  replicas: 1
  strategy: {type: Recreate}
  selector:
    matchLabels: {app.kubernetes.io/name: router}
  template:
    metadata:
      labels: {app.kubernetes.io/name: router, app.kubernetes.io/component: bus, app.kubernetes.io/part-of: geonav}
    spec:
      enableServiceLinks: false  # no <SERVICE>_PORT variables that could collide with GEONAV_* settings
      automountServiceAccountToken: false
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
        seccompProfile: {type: RuntimeDefault}
      terminationGracePeriodSeconds: 15
      containers:
        - name: router
          image: geonav:0.1.0
          imagePullPolicy: IfNotPresent
          command: ["geonav", "serve", "router"]
          env:
            - {name: GEONAV_ROUTER_LISTEN, value: '["tcp/0.0.0.0:7447"]'}
            - {name: GEONAV_ROUTER_CONFIG_FILE, value: /etc/geonav/zenoh/router.json5}
          ports:
            - {name: zenoh, containerPort: 7447, protocol: TCP}
          readinessProbe:
            tcpSocket: {port: zenoh}
            periodSeconds: 5
          livenessProbe:
            tcpSocket: {port: zenoh}
            initialDelaySeconds: 10
            periodSeconds: 10
          resources:
            requests: {cpu: 100m, memory: 128Mi}
            limits: {cpu: "1", memory: 512Mi}
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities: {drop: [ALL]}
          volumeMounts:
            - {name: config, mountPath: /etc/geonav/zenoh, readOnly: true}
            - {name: tmp, mountPath: /tmp}
      volumes:
        - name: config
          configMap: {name: zenoh-router}
        - name: tmp
          emptyDir: {}
---
apiVersion: v1
kind: Service
metadata:
  name: router
  namespace: geonav
  labels: {app.kubernetes.io/name: router, app.kubernetes.io/part-of: geonav}
spec:
  selector: {app.kubernetes.io/name: router}
  ports:
    - {name: zenoh, port: 7447, targetPort: zenoh, protocol: TCP}
