# kubectl apply -k deploy/k8s (see deploy/README.md). The token is read from the file
# deploy/k8s/token, which is never committed (.gitignore):
#   openssl rand -hex 32 > deploy/k8s/token
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
namespace: eant
resources:
  - namespace.yaml
  - master-pvc.yaml
  - master-deployment.yaml
  - master-service.yaml
  - worker-deployment.yaml
secretGenerator:
  - name: eant-token
    files:
      - token
# Where the image was pushed: kustomize edit set image eant-cluster=REGISTRY/eant-cluster:TAG
images:
  - name: eant-cluster
    newTag: latest
