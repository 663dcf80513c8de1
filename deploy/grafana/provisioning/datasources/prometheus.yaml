# Grafana datasource provisioning: the Prometheus that scrapes datcos-server
# (see ../../prometheus.yml). Copy to /etc/grafana/provisioning/datasources/.
apiVersion: 1
datasources:
  - name: Prometheus
    uid: prometheus
    type: prometheus
    access: proxy
    url: http://localhost:9090
    isDefault: true
