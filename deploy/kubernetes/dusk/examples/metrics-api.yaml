# Scaling on the coordinator's own GET /metrics (dusk_queue_depth) instead of
# the database: KEDA needs no database connection and no Prometheus, only the
# worker token (it may read metrics but cannot submit or read frames). The
# gauge counts queued tasks, not those being rendered (README.md, "Scaling").
#
# The bucket here is an object store inside the cluster on plain http
# (objects.allowHttp), e.g. MinIO in the namespace "storage".

image:
  repository: registry.example.com/render/dusk
  tag: "0.1.0"

objects:
  url: s3://dusk/farm
  endpoint: http://minio.storage.svc.cluster.local:9000
  allowHttp: true

worker:
  threads: 4
  memory: 4Gi

autoscaling:
  trigger: metrics-api
  maxReplicas: 16
