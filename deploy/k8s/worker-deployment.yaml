# The workers: stateless, as many as `replicas` (kubectl scale deployment/eant-worker
# --replicas=N). No Service: they dial the master, nobody dials them.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: eant-worker
  labels:
    app.kubernetes.io/name: eant
    app.kubernetes.io/component: worker
spec:
  replicas: 2
  selector:
    matchLabels:
      app.kubernetes.io/name: eant
      app.kubernetes.io/component: worker
  template:
    metadata:
      labels:
        app.kubernetes.io/name: eant
        app.kubernetes.io/component: worker
    spec:
      # SIGTERM: a worker stops pulling jobs, finishes the ones it holds and leaves. Allow
      # the longest job of the experiment (minutes with the paper's settings); a worker
      # killed sooner loses nothing, its job is re-run elsewhere after its lease.
      terminationGracePeriodSeconds: 600
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
      containers:
        - name: worker
          image: eant-cluster:latest
          imagePullPolicy: IfNotPresent
          # Its name in the master's logs and status is the pod's (host-pid); its
          # optimisation threads follow the CPU limit.
          args:
            - worker
            - --master
            - http://eant-master:50051
            - --token-file
            - /etc/eant/token/token
            - --log-format
            - json
          resources:
            requests:
              cpu: "2"
              memory: 256Mi
            limits:
              cpu: "2"
              memory: 1Gi
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: ["ALL"]
          volumeMounts:
            - name: token
              mountPath: /etc/eant/token
              readOnly: true
      volumes:
        - name: token
          secret:
            secretName: eant-token
