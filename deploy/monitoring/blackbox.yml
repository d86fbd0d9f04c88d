# Blackbox exporter module probing a dusk replica's readiness
# (GET /v1/ready: 200 when its database and bucket answer, 503 naming the
# one that does not). Used by the "dusk-ready" job in prometheus.yml.
modules:
  dusk_ready:
    prober: http
    timeout: 10s  # the replica gives each dependency 3 s
    http:
      method: GET
      valid_status_codes: [200]
      fail_if_body_not_matches_regexp: ['"status":\s*"ready"']
      tls_config:
        ca_file: /etc/prometheus/dusk-ca.pem  # the farm's CA; drop for a public CA
