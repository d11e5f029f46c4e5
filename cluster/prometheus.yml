# Prometheus config for watching garla experiments (Debian's `prometheus` package, 2.42).
#
# Every `garla experiment --out DIR` keeps DIR/prometheus-targets.json listing the /metrics
# endpoints of its live runs (Prometheus file-based service discovery). Link the experiments
# you want to watch into targets/ next to this file, one link each, then start Prometheus:
#
#   ln -s "$PWD/runs/quick-switch/prometheus-targets.json" cluster/targets/quick-switch.json
#   prometheus --config.file=cluster/prometheus.yml --storage.tsdb.path=runs/prometheus-data
#
# (Paths in file_sd_configs are taken from this file's folder.) Runs on other machines must
# serve on an address Prometheus reaches: `garla experiment --metrics-bind 0.0.0.0`.
# Every series carries the run's `run`, `agent` and `seed` labels (constant labels of its
# metrics) and the `experiment` label of its targets file.
global:
  scrape_interval: 5s
  evaluation_interval: 5s

scrape_configs:
  - job_name: garla
    file_sd_configs:
      - files: ["targets/*.json"]
        # Links are not watched for changes of what they point to: reread every 5 s.
        refresh_interval: 5s
  # The main job (scripts/main-job.sh) and any `garla train --metrics 127.0.0.1:9100`.
  - job_name: garla-train
    static_configs:
      - targets: ["127.0.0.1:9100"]
