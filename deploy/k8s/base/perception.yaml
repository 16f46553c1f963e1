# The perception dispatcher: hands each frame to one live worker and publishes the detections.
# One replica: two dispatchers would both take every frame.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: perception
  namespace: geonav
  labels: {app.kubernetes.io/name: perception, app.kubernetes.io/component: perception, app.kubernetes.io/part-of: geonav}
spec:
  replicas: 1
  strategy: {type: Recreate}
  selector:
    matchLabels: {app.kubernetes.io/name: perception}
  template:
    metadata:
      labels: {app.kubernetes.io/name: perception, app.kubernetes.io/component: perception, app.kubernetes.io/part-of: geonav}
      annotations: {prometheus.io/scrape: "true", prometheus.io/port: "8102", prometheus.io/path: /metrics}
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
      containers:
        - name: perception
          image: geonav:0.1.0
          imagePullPolicy: IfNotPresent
          command: ["geonav", "serve", "perception"]
          env:
            - {name: GEONAV_ZENOH_ENDPOINT, value: tls/router:7447}  # mutual TLS (docs/reliability.md, "Trust model")
            - {name: GEONAV_ZENOH_TLS_ROOT_CA, value: /etc/geonav/tls/ca.pem}
            - {name: GEONAV_ZENOH_TLS_CERTIFICATE, value: /etc/geonav/tls/tls.crt}
            - {name: GEONAV_ZENOH_TLS_PRIVATE_KEY, value: /etc/geonav/tls/tls.key}
            - name: GEONAV_STACK_TOKEN  # the internal APIs' bearer (docs/reliability.md, "Trust model")
              valueFrom:
                secretKeyRef: {name: geonav-secrets, key: stack-token, optional: false}
            - {name: GEONAV_PERCEPTION_HOST, value: 0.0.0.0}
            - {name: GEONAV_PERCEPTION_DATA_DIR, value: /var/lib/geonav/data}
            - {name: GEONAV_ZENOH_USER, value: perception}  # its bus login (docs/reliability.md, "Trust model")
            - name: GEONAV_ZENOH_PASSWORD
              valueFrom:
                secretKeyRef: {name: geonav-secrets, key: zenoh-perception, optional: false}
          ports:
            - {name: http, containerPort: 8102, protocol: TCP}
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
              - {key: perception.pem, path: tls.crt}
              - {key: perception.key, path: tls.key}
            defaultMode: 0440  # root:fsGroup (10001): this pod's user reads it, no one else
        - name: data
          emptyDir: {}
        - name: tmp
          emptyDir: {}
---
apiVersion: v1
kind: Service
metadata:
  name: perception
  namespace: geonav
  labels: {app.kubernetes.io/name: perception, app.kubernetes.io/part-of: geonav}
spec:
  selector: {app.kubernetes.io/name: perception}
  ports:
    - {name: http, port: 8102, targetPort: http, protocol: TCP}
