# A farm on services that already exist outside the cluster: a managed
# PostgreSQL and an S3 bucket (AWS, or any S3-compatible store over https).
#
#   helm install farm deploy/kubernetes/dusk -f deploy/kubernetes/dusk/examples/external.yaml \
#     --set-file tokens.client=client.token --set-file tokens.worker=worker.token \
#     --set database.url=postgres://dusk:PASSWORD@db.internal:5432/dusk \
#     --set objects.accessKeyId=AKIA... --set objects.secretAccessKey=...
#
# The chart creates the three Secrets from these values (existingSecret: "").
# The CHANGE-ME placeholders below stand for what the --set flags above
# give; keep real secrets out of files under version control.

image:
  repository: registry.example.com/render/dusk
  tag: "0.1.0"

tokens:
  existingSecret: ""
  client: CHANGE-ME-client-token
  worker: CHANGE-ME-worker-token

database:
  existingSecret: ""
  url: postgres://dusk:CHANGE-ME@db.internal.example.com:5432/dusk
  # 3 replicas × (16 + 1) = 51 of the server's 100 connections.
  pool: 16

objects:
  url: s3://render-farm/dusk
  endpoint: https://s3.internal.example.com
  region: eu-west-1
  existingSecret: ""
  accessKeyId: CHANGE-ME-access-key-id
  secretAccessKey: CHANGE-ME-secret-access-key

coordinator:
  replicas: 3
  resources:
    requests:
      cpu: 500m
      memory: 1Gi
    limits:
      memory: 4Gi

# Users submit from outside the cluster: dusk --coordinator https://farm.example.com
ingress:
  enabled: true
  className: nginx
  host: farm.example.com
  tlsSecretName: farm-example-com-tls
  annotations:
    nginx.ingress.kubernetes.io/proxy-body-size: 256m
    nginx.ingress.kubernetes.io/proxy-read-timeout: "120"

worker:
  threads: 8
  memory: 8Gi
  cacheLimitMiB: 8192
  nodeSelector:
    node-role.example.com/render: "true"
  tolerations:
    - key: render
      operator: Exists
      effect: NoSchedule

autoscaling:
  trigger: postgresql
  maxReplicas: 40
  postgresql:
    # KEDA reads through a read-only user of its own:
    #   CREATE ROLE keda LOGIN PASSWORD '...'; GRANT SELECT ON tasks, jobs TO keda;
    #   kubectl create secret generic dusk-keda-database \
    #     --from-literal=url='postgres://keda:PASSWORD@db.internal.example.com:5432/dusk?sslmode=require'
    existingSecret: dusk-keda-database
    existingSecretKey: url
  # Hold 4 workers while KEDA cannot read the database.
  fallback:
    failureThreshold: 3
    replicas: 4
