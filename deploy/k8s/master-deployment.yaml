# One master. Recreate, never two at once: a single master owns the run directory, and
# a new one continues the old one's checkpoint (--continue).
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
      # SIGTERM ends the run after its last finished generation: the workers are told,
      # and given up to 20 s to leave.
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
          ports:
            - name: grpc
              containerPort: 50051
          # grpc.health.v1 answers without the token; it turns NOT_SERVING when the run
          # ends or is stopped.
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
