apiVersion: v1
kind: Namespace
metadata:
  name: geonav
  labels:
    app.kubernetes.io/part-of: geonav
    # The pods run as non-root with a read-only root file system and no privilege escalation.
    pod-security.kubernetes.io/enforce: restricted
