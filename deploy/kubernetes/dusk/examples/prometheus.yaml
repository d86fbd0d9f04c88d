# Scaling through a Prometheus server that already scrapes the coordinators
# (README.md, "Scaling", has a scrape job: /metrics needs a bearer token).

image:
  repository: registry.example.com/render/dusk
  tag: "0.1.0"

autoscaling:
  trigger: prometheus
  maxReplicas: 20
  prometheus:
    serverAddress: http://prometheus-operated.monitoring.svc.cluster.local:9090
