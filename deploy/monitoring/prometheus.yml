# Example Prometheus configuration for a dusk farm: scrape every coordinator
# replica's /metrics, probe every replica's /v1/ready through the blackbox
# exporter (blackbox.yml), and load alerts.yml. Merge into your own
# prometheus.yml; the job names are the ones alerts.yml uses.

global:
  scrape_interval: 15s
  evaluation_interval: 15s

rule_files:
  - alerts.yml

scrape_configs:
  # /metrics needs a token (client or worker). There is no read-only
  # metrics token: give Prometheus the worker token (it can lease and upload
  # tiles, not submit, cancel or read frames), root:prometheus 0640.
  # Scrape every replica, not the load balancer: counters are per replica.
  - job_name: dusk-coordinator
    scheme: https
    tls_config:
      ca_file: /etc/prometheus/dusk-ca.pem  # the farm's CA; drop for a public CA
    authorization:
      type: Bearer
      credentials_file: /etc/prometheus/dusk-worker.token
    static_configs:
      - targets: ["farm-a:8470", "farm-b:8470", "farm-c:8470"]

  # /v1/ready needs no token. The blackbox exporter (module dusk_ready in
  # blackbox.yml) fetches each URL and reports probe_success.
  - job_name: dusk-ready
    metrics_path: /probe
    params:
      module: [dusk_ready]
    static_configs:
      - targets:
          - https://farm-a:8470/v1/ready
          - https://farm-b:8470/v1/ready
          - https://farm-c:8470/v1/ready
    relabel_configs:
      - source_labels: [__address__]
        target_label: __param_target
      - source_labels: [__param_target]
        target_label: instance
      - target_label: __address__
        replacement: 127.0.0.1:9115  # where the blackbox exporter listens
