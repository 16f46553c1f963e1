# Perception workers: the Grounding DINO + SAM backend on one NVIDIA GPU each, scaled on their own
# (HorizontalPodAutoscaler below). Workers have no Service: the dispatcher finds them through their
# liveliness tokens (geonav/@live/perception-worker/<pod name>-<pid>) and sends each frame to one
# worker's own job key. A worker that leaves (scale-down, eviction, crash) drops out of the pool at
# once and the dispatcher re-sends its frames, so episodes go on. Clusters without GPUs: use
# overlays/cpu (the classical OpenCV backend on the CPU image).
apiVersion: apps/v1
kind: Deployment
metadata:
  name: perception-worker
  namespace: geonav
  labels: {app.kubernetes.io/name: perception-worker, app.kubernetes.io/component: perception, app.kubernetes.io/part-of: geonav}
spec:
  # No `replicas`: the HorizontalPodAutoscaler owns the count (kubectl apply would reset it).
  strategy: {type: RollingUpdate, rollingUpdate: {maxSurge: 1, maxUnavailable: 0}}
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
      containers:
        - name: perception-worker
          image: geonav-gpu:0.1.0
          imagePullPolicy: IfNotPresent
          command: ["geonav", "serve", "perception-worker"]
          env:
            - {name: GEONAV_ZENOH_ENDPOINT, value: tcp/router:7447}
            - {name: GEONAV_WORKER_BACKEND, value: gdino_sam}
            - {name: GEONAV_WORKER_DEVICE, value: cuda}
            - {name: GEONAV_WORKER_REQUIRE_CUDA, value: "true"}
            - {name: GEONAV_WORKER_GDINO_DIR, value: /models/grounding-dino}
            - {name: GEONAV_WORKER_SAM_DIR, value: /models/sam}
            - {name: GEONAV_WORKER_BATCH_SIZE, value: "4"}
            - {name: GEONAV_WORKER_TORCH_THREADS, value: "2"}
            - {name: GEONAV_WORKER_HOST, value: 0.0.0.0}
            - {name: GEONAV_WORKER_PORT, value: "8110"}  # /live, /health, /metrics
            - {name: GEONAV_ZENOH_USER, value: perception-worker}  # its bus login (docs/reliability.md, "Trust model")
            - name: GEONAV_ZENOH_PASSWORD
              valueFrom:
                secretKeyRef: {name: geonav-secrets, key: zenoh-perception-worker, optional: false}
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
      volumes:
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
  scaleTargetRef: {apiVersion: apps/v1, kind: Deployment, name: perception-worker}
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
