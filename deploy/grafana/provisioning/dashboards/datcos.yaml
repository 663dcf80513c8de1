# Grafana dashboard provisioning: loads datcos-server.json from the folder
# it is copied to. Copy to /etc/grafana/provisioning/dashboards/ and the
# dashboard to /var/lib/grafana/dashboards/datcos/.
apiVersion: 1
providers:
  - name: datcos
    folder: datcos
    type: file
    disableDeletion: false
    allowUiUpdates: true
    options:
      path: /var/lib/grafana/dashboards/datcos
      foldersFromFilesStructure: false
