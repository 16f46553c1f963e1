# PodDisruptionBudgets for what runs more than one replica. A voluntary disruption (node drain,
# cluster upgrade) takes at most one worker and one orchestrator replica at a time, and always
# leaves a reasoner serving. An evicted orchestrator's runs move to the other replica once their
# lease runs out, or come back to it at once when it restarts under its name (orchestrator.yaml);
# an evicted memory (simulator) replica hands its episodes back as it stops and another takes them on.
# The single-replica Deployments (router, perception) have none:
# a budget on one replica either blocks every drain (minAvailable: 1) or allows everything; they
# restart from their claims instead and their clients retry.
apiVersion: policy/v1
kind: PodDisruptionBudget
metadata:
  name: perception-worker
  namespace: geonav
  labels: {app.kubernetes.io/name: perception-worker, app.kubernetes.io/part-of: geonav}
spec:
  maxUnavailable: 1
  selector:
    matchLabels: {app.kubernetes.io/name: perception-worker}
---
apiVersion: policy/v1
kind: PodDisruptionBudget
metadata:
  name: reasoner
  namespace: geonav
  labels: {app.kubernetes.io/name: reasoner, app.kubernetes.io/part-of: geonav}
spec:
  minAvailable: 1
  selector:
    matchLabels: {app.kubernetes.io/name: reasoner}
---
apiVersion: policy/v1
kind: PodDisruptionBudget
metadata:
  name: orchestrator
  namespace: geonav
  labels: {app.kubernetes.io/name: orchestrator, app.kubernetes.io/part-of: geonav}
spec:
  maxUnavailable: 1
  selector:
    matchLabels: {app.kubernetes.io/name: orchestrator}
---
apiVersion: policy/v1
kind: PodDisruptionBudget
metadata:
  name: memory
  namespace: geonav
  labels: {app.kubernetes.io/name: memory, app.kubernetes.io/part-of: geonav}
spec:
  maxUnavailable: 1
  selector:
    matchLabels: {app.kubernetes.io/name: memory}
---
apiVersion: policy/v1
kind: PodDisruptionBudget
metadata:
  name: simulator
  namespace: geonav
  labels: {app.kubernetes.io/name: simulator, app.kubernetes.io/part-of: geonav}
spec:
  maxUnavailable: 1
  selector:
    matchLabels: {app.kubernetes.io/name: simulator}
