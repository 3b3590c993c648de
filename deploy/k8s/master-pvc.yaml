# The master's run directory: config.toml, generations.jsonl, champion.json and the
# checkpoint.json a restarted master continues from.
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: eant-run
  labels:
    app.kubernetes.io/name: eant
    app.kubernetes.io/component: master
spec:
  accessModes: ["ReadWriteOnce"]
  resources:
    requests:
      storage: 1Gi
