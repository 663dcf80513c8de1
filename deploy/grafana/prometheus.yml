# Prometheus scrape of the coach server's /metrics (its HTTP port, 8080 by
# default). One job per server; at a venue with several teams' servers, list
# each under targets: the dashboard's "Server" variable picks among them.
global:
  scrape_interval: 5s
scrape_configs:
  - job_name: datcos-server
    metrics_path: /metrics
    static_configs:
      - targets: ["localhost:8080"]
