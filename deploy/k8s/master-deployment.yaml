# One master. Recreate, never two at once: a single master owns the run directory, and
# a new one continues the old one's checkpoint (--continue). A Deployment restarts any
# container that exits, so the master lingers once the run has finished (--linger):
# status, health and the dashboard stay up until the pod is deleted or scaled to 0.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: eant-master
  labels:
    app.kubernetes.io/name: eant
    app.kubernetes.io/component: master
spec:
  replicas: 1
  strategy:
    type: Recreate
  selector:
    matchLabels:
      app.kubernetes.io/name: eant
      app.kubernetes.io/component: master
  template:
    metadata:
      labels:
        app.kubernetes.io/name: eant
        app.kubernetes.io/component: master
    spec:
      # SIGTERM ends the run after its last finished generation (exit 143): the workers
      # are told, and given up to 20 s to leave. A lingering master exits 0.
      terminationGracePeriodSeconds: 60
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
      containers:
        - name: master
          image: eant-cluster:latest
          imagePullPolicy: IfNotPresent
          args:
            - master
            - run
            - --continue
            - --workers
            - "0"
            - --listen
            - 0.0.0.0:50051
            - --config
            - /usr/share/eant/experiments/quick.toml
            - --out
            - /var/lib/eant/run
            - --token-file
            - /etc/eant/token/token
            - --log-format
            - json
            - --linger
            # The dashboard, /metrics and /healthz; every route but /healthz needs the
            # token (Authorization: Bearer TOKEN, or ?token=TOKEN for the page).
            - --http
            - 0.0.0.0:8080
          ports:
            - name: grpc
              containerPort: 50051
            - name: http
              containerPort: 8080
          # grpc.health.v1 answers without the token. The probes ask for the overall
          # status (""): SERVING during the run and while the master lingers after it,
          # NOT_SERVING as it shuts down.
          readinessProbe:
            grpc:
              port: 50051
            periodSeconds: 5
          livenessProbe:
            grpc:
              port: 50051
            initialDelaySeconds: 10
            periodSeconds: 20
            failureThreshold: 6
          resources:
            requests:
              cpu: 250m
              memory: 256Mi
            limits:
              memory: 1Gi
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: ["ALL"]
          volumeMounts:
            - name: run
              mountPath: /var/lib/eant
            - name: token
              mountPath: /etc/eant/token
              readOnly: true
      volumes:
        - name: run
          persistentVolumeClaim:
            claimName: eant-run
        - name: token
          secret:
            secretName: eant-token
