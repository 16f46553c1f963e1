# Perception workers: the Grounding DINO + SAM backend on one NVIDIA GPU each, scaled on their own
# (HorizontalPodAutoscaler below). The dispatcher finds them through their liveliness tokens
# (geonav/@live/perception-worker/<pod name>) and sends each frame to one worker's own job key. A
# worker that leaves (scale-down, eviction, crash) drops out of the pool at once and the dispatcher
# re-sends its frames, so episodes go on. Clusters without GPUs: use overlays/cpu (the classical
# OpenCV backend on the CPU image).
#
# A StatefulSet, so that each pod has a stable name, perception-worker-<ordinal>, which is its worker
# id, and its own bus login worker-perception-worker-<ordinal>: the router's ACL lets that login
# answer only that worker's job key (services/cli/stack_acl.py::k8s_config), as under `geonav up`.
# The Secret geonav-worker-logins (`geonav secrets --workers N`: a password, key and certificate
# per ordinal) is mounted into the init container only; it copies this pod's own three files and
# the CA into a memory-backed emptyDir, the only login material the worker container sees.
apiVersion: v1
kind: Service
metadata:
  name: perception-worker  # headless: gives the StatefulSet its pods' names, routes nothing
  namespace: geonav
  labels: {app.kubernetes.io/name: perception-worker, app.kubernetes.io/part-of: geonav}
spec:
  clusterIP: None
  selector: {app.kubernetes.io/name: perception-worker}
  ports:
    - {name: http, port: 8110, targetPort: http, protocol: TCP}
---
apiVersion: apps/v1
kind: StatefulSet
metadata:
  name: perception-worker
  namespace: geonav
  labels: {app.kubernetes.io/name: perception-worker, app.kubernetes.io/component: perception, app.kubernetes.io/part-of: geonav}
spec:
  # No `replicas`: the HorizontalPodAutoscaler owns the count (kubectl apply would reset it).
  serviceName: perception-worker
  podManagementPolicy: Parallel  # workers are independent: start and stop them together
  updateStrategy: {type: RollingUpdate}
  selector:
    matchLabels: {app.kubernetes.io/name: perception-worker}
  template:
    metadata:
      labels: {app.kubernetes.io/name: perception-worker, app.kubernetes.io/component: perception, app.kubernetes.io/part-of: geonav}
      annotations: {prometheus.io/scrape: "true", prometheus.io/port: "8110", prometheus.io/path: /metrics}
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
      tolerations:
        - {key: nvidia.com/gpu, operator: Exists, effect: NoSchedule}  # the usual taint of GPU node pools
      initContainers:
        # Picks this pod's login out of the Secret: a pod beyond `geonav secrets --workers N` has
        # none and stops here with a message instead of joining without an identity.
        - name: login
          image: geonav:0.1.0
          imagePullPolicy: IfNotPresent
          command:
            - sh
            - -c
            - |
              set -eu
              umask 077
              for f in "$POD_NAME.password" "$POD_NAME.pem" "$POD_NAME.key" ca.pem; do
                [ -r "/logins/$f" ] || { echo "no $f in Secret geonav-worker-logins: run geonav secrets --workers N with N above this ordinal" >&2; exit 1; }
              done
              cp "/logins/$POD_NAME.password" /own/password
              cp "/logins/$POD_NAME.pem" /own/tls.crt
              cp "/logins/$POD_NAME.key" /own/tls.key
              cp /logins/ca.pem /own/ca.pem
          env:
            - name: POD_NAME
              valueFrom: {fieldRef: {fieldPath: metadata.name}}
          resources:
            requests: {cpu: 10m, memory: 16Mi}
            limits: {cpu: 100m, memory: 64Mi}
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities: {drop: [ALL]}
          volumeMounts:
            - {name: all-logins, mountPath: /logins, readOnly: true}
            - {name: login, mountPath: /own}
      containers:
        - name: perception-worker
          image: geonav-gpu:0.1.0
          imagePullPolicy: IfNotPresent
          command: ["geonav", "serve", "perception-worker"]
          env:
            - name: GEONAV_WORKER_WORKER_ID  # the pod name, perception-worker-<ordinal>: its job key and login
              valueFrom: {fieldRef: {fieldPath: metadata.name}}
            - {name: GEONAV_ZENOH_ENDPOINT, value: tls/router:7447}  # mutual TLS with its own certificate
            - {name: GEONAV_ZENOH_TLS_ROOT_CA, value: /run/geonav/login/ca.pem}
            - {name: GEONAV_ZENOH_TLS_CERTIFICATE, value: /run/geonav/login/tls.crt}
            - {name: GEONAV_ZENOH_TLS_PRIVATE_KEY, value: /run/geonav/login/tls.key}
            - {name: GEONAV_WORKER_BACKEND, value: gdino_sam}
            - {name: GEONAV_WORKER_DEVICE, value: cuda}
            - {name: GEONAV_WORKER_REQUIRE_CUDA, value: "true"}
            - {name: GEONAV_WORKER_GDINO_DIR, value: /models/grounding-dino}
            - {name: GEONAV_WORKER_SAM_DIR, value: /models/sam}
            - {name: GEONAV_WORKER_BATCH_SIZE, value: "4"}
            - {name: GEONAV_WORKER_TORCH_THREADS, value: "2"}
            - {name: GEONAV_WORKER_HOST, value: 0.0.0.0}
            - {name: GEONAV_WORKER_PORT, value: "8110"}  # /live, /health, /metrics
            - {name: GEONAV_ZENOH_USER, value: worker-$(GEONAV_WORKER_WORKER_ID)}  # its own bus login ("Trust model")
            - {name: GEONAV_ZENOH_PASSWORD_FILE, value: /run/geonav/login/password}
          ports:
            - {name: http, containerPort: 8110, protocol: TCP}
          # Loading two models onto the GPU: up to 10 minutes before /live answers.
          startupProbe:
            httpGet: {path: /live, port: http}
            periodSeconds: 10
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
            requests: {cpu: "2", memory: 8Gi, nvidia.com/gpu: 1}
            limits: {cpu: "4", memory: 16Gi, nvidia.com/gpu: 1}
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities: {drop: [ALL]}
          volumeMounts:
            - {name: models, mountPath: /models, readOnly: true}
            - {name: tmp, mountPath: /tmp}
            - {name: login, mountPath: /run/geonav/login, readOnly: true}
      volumes:
        - name: all-logins  # every ordinal's login: mounted into the init container only
          secret:
            secretName: geonav-worker-logins
            defaultMode: 0440
        - name: login  # this pod's own login, copied by the init container; never on the node's disk
          emptyDir: {medium: Memory, sizeLimit: 1Mi}
        - name: models
          persistentVolumeClaim: {claimName: perception-models, readOnly: true}
        - name: tmp
          emptyDir: {}
---
# CPU utilisation is what every cluster can measure. A better signal is the dispatcher's backlog
# (perception_queue_depth on perception:8102/metrics); deploy/README.md shows that variant for
# clusters with a Prometheus adapter.
apiVersion: autoscaling/v2
kind: HorizontalPodAutoscaler
metadata:
  name: perception-worker
  namespace: geonav
  labels: {app.kubernetes.io/name: perception-worker, app.kubernetes.io/part-of: geonav}
spec:
  scaleTargetRef: {apiVersion: apps/v1, kind: StatefulSet, name: perception-worker}
  minReplicas: 1
  maxReplicas: 8
  metrics:
    - type: Resource
      resource:
        name: cpu
        target: {type: Utilization, averageUtilization: 70}
  behavior:
    scaleUp:
      stabilizationWindowSeconds: 30
      policies: [{type: Pods, value: 2, periodSeconds: 60}]
    scaleDown:
      # Slowly: a leaving worker costs the re-dispatch of its in-flight frames.
      stabilizationWindowSeconds: 300
      policies: [{type: Pods, value: 1, periodSeconds: 120}]
