apiVersion: v1
kind: Namespace
metadata:
  name: eant
  labels:
    app.kubernetes.io/part-of: eant-cluster
