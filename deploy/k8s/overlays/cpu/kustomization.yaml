# GeoNav on a cluster without GPUs: the perception workers run the classical OpenCV backend from
# the CPU image, request no nvidia.com/gpu and mount no models.
#
#   kubectl apply -k deploy/k8s/overlays/cpu
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
resources:
  - ../../base
patches:
  - target: {group: apps, version: v1, kind: StatefulSet, name: perception-worker}
    patch: |-
      - op: replace
        path: /spec/template/spec/containers/0/image
        value: geonav:0.1.0
      - op: replace
        path: /spec/template/spec/containers/0/env
        value:
          - name: GEONAV_WORKER_WORKER_ID  # the pod name, perception-worker-<ordinal> (see base)
            valueFrom: {fieldRef: {fieldPath: metadata.name}}
          - {name: GEONAV_ZENOH_ENDPOINT, value: tls/router:7447}
          - {name: GEONAV_ZENOH_TLS_ROOT_CA, value: /run/geonav/login/ca.pem}
          - {name: GEONAV_ZENOH_TLS_CERTIFICATE, value: /run/geonav/login/tls.crt}
          - {name: GEONAV_ZENOH_TLS_PRIVATE_KEY, value: /run/geonav/login/tls.key}
          - {name: GEONAV_WORKER_BACKEND, value: classical}
          - {name: GEONAV_WORKER_TORCH_THREADS, value: "1"}
          - {name: GEONAV_WORKER_HOST, value: 0.0.0.0}
          - {name: GEONAV_WORKER_PORT, value: "8110"}
          - {name: GEONAV_ZENOH_USER, value: worker-$(GEONAV_WORKER_WORKER_ID)}  # its own bus login (docs/reliability.md, "Trust model")
          - {name: GEONAV_ZENOH_PASSWORD_FILE, value: /run/geonav/login/password}
      - op: replace
        path: /spec/template/spec/containers/0/resources
        value:
          requests: {cpu: "1", memory: 1Gi}
          limits: {cpu: "2", memory: 2Gi}
      - op: replace
        path: /spec/template/spec/containers/0/startupProbe/failureThreshold
        value: 30
      - op: replace
        path: /spec/template/spec/containers/0/volumeMounts
        value:
          - {name: tmp, mountPath: /tmp}
          - {name: login, mountPath: /run/geonav/login, readOnly: true}
      - op: replace
        path: /spec/template/spec/volumes
        value:
          - {name: tmp, emptyDir: {}}
          - {name: all-logins, secret: {secretName: geonav-worker-logins, defaultMode: 0440}}
          - {name: login, emptyDir: {medium: Memory, sizeLimit: 1Mi}}
      - op: remove
        path: /spec/template/spec/tolerations
  - patch: |-
      $patch: delete
      apiVersion: v1
      kind: PersistentVolumeClaim
      metadata:
        name: perception-models
        namespace: geonav
  # CPU workers scale further on a CPU cluster.
  - target: {group: autoscaling, version: v2, kind: HorizontalPodAutoscaler, name: perception-worker}
    patch: |-
      - op: replace
        path: /spec/maxReplicas
        value: 16
