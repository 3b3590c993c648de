# The address workers dial: http://eant-master:50051 inside the namespace. The
# dashboard and /metrics (with the token): http://eant-master:8080/.
apiVersion: v1
kind: Service
metadata:
  name: eant-master
  labels:
    app.kubernetes.io/name: eant
    app.kubernetes.io/component: master
spec:
  selector:
    app.kubernetes.io/name: eant
    app.kubernetes.io/component: master
  ports:
    - name: grpc
      port: 50051
      targetPort: grpc
      appProtocol: grpc
    - name: http
      port: 8080
      targetPort: http
      appProtocol: http
