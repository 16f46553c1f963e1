# The reasoner's multimodal chat model served by vLLM's OpenAI-compatible API on one GPU.
# Weights: a from_pretrained directory copied into the claim `reasoner-model` beforehand (e.g. by a
# Job or `kubectl cp`); nothing is downloaded at start (HF_HUB_OFFLINE). The reasoner's `llm`
# backend reaches it at http://vllm:8000/v1 (deploy/k8s/kustomization.yaml sets that).
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: reasoner-model
  namespace: geonav
  labels: {app.kubernetes.io/name: vllm, app.kubernetes.io/part-of: geonav}
spec:
  accessModes: [ReadWriteOnce]
  resources:
    requests: {storage: 60Gi}
---
apiVersion: apps/v1
kind: Deployment
metadata:
  name: vllm
  namespace: geonav
  labels: {app.kubernetes.io/name: vllm, app.kubernetes.io/component: llm-engine, app.kubernetes.io/part-of: geonav}
spec:
  replicas: 1
  strategy: {type: Recreate}  # one GPU, one ReadWriteOnce claim
  selector:
    matchLabels: {app.kubernetes.io/name: vllm}
  template:
    metadata:
      labels: {app.kubernetes.io/name: vllm, app.kubernetes.io/component: llm-engine, app.kubernetes.io/part-of: geonav}
      annotations: {prometheus.io/scrape: "true", prometheus.io/port: "8000", prometheus.io/path: /metrics}
    spec:
      enableServiceLinks: false
      automountServiceAccountToken: false
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
        seccompProfile: {type: RuntimeDefault}
      terminationGracePeriodSeconds: 60
      tolerations:
        - {key: nvidia.com/gpu, operator: Exists, effect: NoSchedule}
      containers:
        - name: vllm
          image: vllm/vllm-openai:v0.11.0
          imagePullPolicy: IfNotPresent
          args:
            - --model=/models/reasoner
            - --served-model-name=geonav-reasoner
            - --host=0.0.0.0
            - --port=8000
            - --max-model-len=16384
            - --limit-mm-per-prompt={"image":2}
            - --generation-config=vllm
          env:
            - {name: HF_HUB_OFFLINE, value: "1"}
            - {name: TRANSFORMERS_OFFLINE, value: "1"}
            - {name: HOME, value: /tmp}  # caches (torch.compile, triton) go to the writable emptyDir
            - {name: VLLM_CACHE_ROOT, value: /tmp/vllm}
          ports:
            - {name: http, containerPort: 8000, protocol: TCP}
          # Loading the weights and capturing CUDA graphs takes minutes: 120 x 10 s of start-up budget.
          startupProbe:
            httpGet: {path: /health, port: http}
            periodSeconds: 10
            failureThreshold: 120
          readinessProbe:
            httpGet: {path: /health, port: http}
            periodSeconds: 5
            timeoutSeconds: 3
            failureThreshold: 3
          livenessProbe:
            httpGet: {path: /health, port: http}
            periodSeconds: 15
            timeoutSeconds: 5
            failureThreshold: 4
          resources:
            requests: {cpu: "2", memory: 16Gi, nvidia.com/gpu: 1}
            limits: {cpu: "8", memory: 48Gi, nvidia.com/gpu: 1}
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities: {drop: [ALL]}
          volumeMounts:
            - {name: model, mountPath: /models/reasoner, readOnly: true}
            - {name: tmp, mountPath: /tmp}
            - {name: shm, mountPath: /dev/shm}
      volumes:
        - name: model
          persistentVolumeClaim: {claimName: reasoner-model, readOnly: true}
        - name: tmp
          emptyDir: {}
        - name: shm
          emptyDir: {medium: Memory, sizeLimit: 8Gi}
---
apiVersion: v1
kind: Service
metadata:
  name: vllm
  namespace: geonav
  labels: {app.kubernetes.io/name: vllm, app.kubernetes.io/part-of: geonav}
spec:
  selector: {app.kubernetes.io/name: vllm}
  ports:
    - {name: http, port: 8000, targetPort: http, protocol: TCP}
