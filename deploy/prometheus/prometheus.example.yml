# A lab's Prometheus scraping several omnilux rigs: one target per rig's control server
# (daemon.http_listen in its rig.toml), GET /metrics. A rig that listens beyond loopback
# requires its daemon.http_token, which the scrape sends as the bearer token.
global:
  scrape_interval: 15s
  evaluation_interval: 1m
rule_files:
  - /etc/prometheus/omnilux.rules.yml
scrape_configs:
  - job_name: omnilux
    metrics_path: /metrics
    authorization:
      credentials_file: /etc/prometheus/omnilux.token
    static_configs:
      - targets: ["rig-a.lab:8480", "rig-b.lab:8480", "rig-c.lab:8480"]
